"""Issue 30: select, report and info on odd tables: a directory, one out of date with its log,
one with another schema or no rows, a copy, a flipped page."""

from __future__ import annotations

import json
import shutil

import polars as pl
import pytest

from sas_pipe import constants as C
from sas_pipe.batch import BATCH_FAILED_EXIT
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec
from sas_pipe.testing.synthetic import SyntheticSpec
from tests.abstractions.conftest import make_run  # noqa: F401  (a fixture, used by name)
from tests.faults._helpers import (
    _flip,
    _invoke,
    _one_line,
    _three_logs,
)
from tests.select.test_cli import select_run


@pytest.mark.fault("issue 30 row 1: a directory at features/<demo>.parquet, then select",
                   "it is left out in one line (a directory, not a feature table), exit 4, "
                   "and the selection is over the other tables (it was skipped silently)")
def test_select_names_a_directory_among_the_tables(tmp_path):
    run, lib = select_run(tmp_path)
    (run / C.FEATURES_DIR / "d1.parquet").unlink()
    (run / C.FEATURES_DIR / "d1.parquet").mkdir()
    result = _invoke("select", run, "--abstractions", lib, "--no-trends", "--bootstrap", "0")
    assert result.exit_code == BATCH_FAILED_EXIT
    line = _one_line(result)
    assert "d1.parquet" in line and "a directory, not a feature table" in line
    summary = json.loads((run / C.SELECTION_DIR / "selection.json").read_text())
    assert summary["n_demos"] == 2 and list(summary["left_out"]) == ["d1.parquet"]


@pytest.fixture
def replaced_log_run(unreported_run, tmp_path):
    """A featurized, selected run whose log demo_0001 was then replaced by another recording."""
    from sas_pipe.robot.spangle.testing.report_log import DemoSpec

    run = shutil.copytree(unreported_run, tmp_path / "run")
    log = run / C.LOGS_DIR / "demo_0001.mcap"
    DemoSpec("demo_0001", 72).write(log)
    return run


@pytest.mark.fault("issue 30 row 7: a log replaced by another recording after featurize, "
                   "then select, report --demo, info",
                   "each compares the table's log_digest with the log: select leaves that "
                   "table out in one line (out of date, run featurize), exit 4; report "
                   "refuses in one line, exit 1; info says which table is out of date (all "
                   "three succeeded silently)")
def test_a_table_out_of_date_with_its_log_is_named(replaced_log_run):
    run = replaced_log_run
    rep = _invoke("report", run, "--demo", "demo_0001", "--no-figures")
    assert rep.exit_code == 1
    line = _one_line(rep)
    assert "demo_0001.parquet: out of date" in line and "sas-pipe featurize" in line
    info = _invoke("info", run)
    assert info.exit_code == 0
    assert "1 out of date with their logs (demo_0001.parquet)" in info.stdout
    sel = _invoke("select", run, "--no-trends", "--bootstrap", "0")
    assert sel.exit_code == BATCH_FAILED_EXIT
    line = _one_line(sel)
    assert "demo_0001.parquet" in line and "out of date" in line and "sas-pipe featurize" in line
    assert json.loads((run / C.SELECTION_DIR / "selection.json").read_text())["n_demos"] == 1


@pytest.mark.fault("a log replaced after a selection that is otherwise up to date, then the same "
                   "select", "select does not skip: the table is named out of date, exit 4 (the "
                   "skip compared the tables, not their logs)")
def test_an_up_to_date_selection_is_redone_when_a_log_is_replaced(unreported_run, tmp_path):
    from sas_pipe.robot.spangle.testing.report_log import DemoSpec

    run = shutil.copytree(unreported_run, tmp_path / "run")
    args = ("select", run, "--no-trends", "--bootstrap", "0")
    assert _invoke(*args).exit_code == 0
    again = _invoke(*args)
    assert again.exit_code == 0 and "up to date" in again.output
    DemoSpec("demo_0001", 72).write(run / C.LOGS_DIR / "demo_0001.mcap")
    sel = _invoke(*args)
    assert sel.exit_code == BATCH_FAILED_EXIT
    line = _one_line(sel)
    assert "demo_0001.parquet" in line and "out of date" in line


def _selection(run):
    return {f: (run / C.SELECTION_DIR / f).read_bytes()
            for f in ("selection.parquet", "fits.parquet")}


def _select_over(tmp_path, name, tables, lib):
    two = tmp_path / name
    (two / C.FEATURES_DIR).mkdir(parents=True)
    for t in tables:
        shutil.copy(t, two / C.FEATURES_DIR)
    assert _invoke("select", two, "--abstractions", lib, "--no-trends", "--bootstrap",
                   "0").exit_code == 0
    return _selection(two)


def _extra_column(k, df, ranges):
    if k:
        return df, ranges
    return df.with_columns(pl.lit(0.5).alias("s.extra.v")), {**ranges, "s.extra.v": [0, 1]}


def _float32(k, df, ranges):
    col = SyntheticSpec().columns()[0]
    return (df.with_columns(pl.col(col).cast(pl.Float32)) if k == 0 else df), ranges


def _no_rows(k, df, ranges):
    return (df.head(0) if k == 0 else df), ranges


@pytest.mark.fault("issue 30 rows 9 and 10: the alphabetically first feature table with an "
                   "extra column, or a Float32 column, or zero rows",
                   "that table is left out in one line (the schema disagrees with the other "
                   "tables', or it has no rows), exit 4; the selection is byte-identical to "
                   "the one over the other two (the two good tables were left out, or the "
                   "empty one was accepted)")
@pytest.mark.parametrize("edit", [_extra_column, _float32, _no_rows],
                         ids=["extra-column", "float32", "zero-rows"])
def test_the_odd_table_is_left_out_not_the_good_ones(tmp_path, edit):
    run, lib = select_run(tmp_path, edit=edit)
    result = _invoke("select", run, "--abstractions", lib, "--no-trends", "--bootstrap", "0")
    assert result.exit_code == BATCH_FAILED_EXIT, result.output
    line = _one_line(result)
    assert "d0.parquet" in line
    assert ("no rows" in line) if edit is _no_rows else ("schema disagrees" in line)
    summary = json.loads((run / C.SELECTION_DIR / "selection.json").read_text())
    assert summary["n_demos"] == 2 and list(summary["left_out"]) == ["d0.parquet"]
    features = run / C.FEATURES_DIR
    assert _selection(run) == _select_over(tmp_path, "two", [features / "d1.parquet",
                                                             features / "d2.parquet"], lib)


@pytest.mark.fault("two feature tables made from the same log (one copied under another name)",
                   "the copy is left out in one line (one demonstration, counted once), exit 4")
def test_a_table_copied_under_another_name_is_one_demonstration(make_run):  # noqa: F811
    run = _three_logs(make_run)
    assert _invoke("featurize", run).exit_code == 0
    shutil.copy(run / C.FEATURES_DIR / "a.parquet", run / C.FEATURES_DIR / "z.parquet")
    from sas_pipe.artifacts.features import feature_tables
    from sas_pipe.batch import Batch
    from sas_pipe.model.config import SelectConfig
    from sas_pipe.select.stage import screen_tables

    batch = Batch("select")
    keep = screen_tables(run, feature_tables(run), batch, SelectConfig())
    assert [p.name for p in keep] == ["a.parquet", "b.parquet", "c.parquet"]
    assert list(batch.failures) == ["z.parquet"]
    assert "same log as a.parquet" in batch.failures["z.parquet"]


@pytest.mark.fault("bytes flipped inside a data page of a feature table, then select",
                   "the page fails its CRC (featurize writes Parquet page checksums, select "
                   "verifies them): that table is left out in one line, exit 4 (a flipped "
                   "float was read silently)")
def test_a_flipped_page_is_caught_by_its_checksum(make_run):  # noqa: F811
    import pyarrow.parquet as pq

    from sas_pipe.artifacts.features import read_verified

    run = make_run(LogSpec(n_steps=40, demo_id="a"))
    assert _invoke("featurize", run).exit_code == 0
    table = run / C.FEATURES_DIR / "a.parquet"
    meta = pq.ParquetFile(table).metadata
    col = next(i for i in range(meta.num_columns)
               if meta.row_group(0).column(i).path_in_schema == "s.arm.q0")
    chunk = meta.row_group(0).column(col)
    start = (chunk.dictionary_page_offset if chunk.has_dictionary_page
             else chunk.data_page_offset)
    _flip(table, start + chunk.total_compressed_size - 6, 2)   # the last page's data
    with pytest.raises(OSError, match="CRC"):
        read_verified(table)

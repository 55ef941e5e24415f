"""Issue 30: featurize on a directory at a table, a damaged attachment, a table edited since,
a dangling link, the same log twice."""

from __future__ import annotations

import shutil

import polars as pl
import pytest

from sas_pipe import constants as C
from sas_pipe.batch import BATCH_FAILED_EXIT
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec
from tests.abstractions.conftest import make_run  # noqa: F401  (a fixture, used by name)
from tests.faults._helpers import (
    _attachment_data,
    _bytes,
    _flip,
    _invoke,
    _no_temps,
    _one_line,
    _tables,
    _three_logs,
)


@pytest.mark.fault("issue 30 row 1: a directory at features/<demo>.parquet, then featurize",
                   "that log fails in one line naming the table (a directory stands there), "
                   "exit 4; the directory is left alone; the other tables untouched")
def test_a_directory_at_a_table_is_one_failed_log(make_run):  # noqa: F811
    run = _three_logs(make_run)
    assert _invoke("featurize", run).exit_code == 0
    before = _bytes(run / C.FEATURES_DIR)
    table = run / C.FEATURES_DIR / "b.parquet"
    table.unlink()
    table.mkdir()
    result = _invoke("featurize", run)
    assert result.exit_code == BATCH_FAILED_EXIT
    line = _one_line(result)
    assert "b.parquet" in line and "a directory stands at that name" in line
    assert table.is_dir()
    after = _bytes(run / C.FEATURES_DIR)
    assert after == {k: v for k, v in before.items() if k != "b.parquet"}
    assert _no_temps(run)


@pytest.mark.fault("issue 30 row 4: 64 bytes flipped inside a start-state attachment "
                   "(state/<segment>.bullet) of a log, then featurize",
                   "the log fails in one line naming the attachment and its CRC, with "
                   "'record it again', exit 4 (it was accepted)")
def test_featurize_checks_attachment_crcs(real_run):
    log = real_run / C.LOGS_DIR / "demo-000001.mcap"
    at, n = _attachment_data(log, "state/approach.bullet")
    _flip(log, at + n // 2)
    result = _invoke("featurize", real_run)
    assert result.exit_code == BATCH_FAILED_EXIT
    line = _one_line(result)
    assert "demo-000001.mcap" in line and "attachment state/approach.bullet fails its CRC" in line
    assert "record it again" in line
    assert _tables(real_run) == ["demo-000000.parquet"]


@pytest.mark.fault("issue 30 row 6: a feature table edited after featurize (a column "
                   "dropped), then featurize",
                   "its digest is not the one featurize wrote (manifest): the table is "
                   "written again, byte-identical to the first; the others up to date (it "
                   "said up to date, and select failed again: a loop)")
def test_featurize_rewrites_a_table_edited_since(make_run):  # noqa: F811
    run = _three_logs(make_run)
    assert _invoke("featurize", run).exit_code == 0
    table = run / C.FEATURES_DIR / "b.parquet"
    good = table.read_bytes()
    meta = pl.read_parquet_metadata(table)
    meta.pop("ARROW:schema", None)
    pl.read_parquet(table).drop("m.navigation.turn").write_parquet(table, metadata=meta)
    result = _invoke("featurize", run)
    assert result.exit_code == 0, result.output
    assert "1 table(s) written, 2 up to date" in result.stdout
    assert table.read_bytes() == good


@pytest.mark.fault("a dangling symbolic link in logs/, then featurize",
                   "it fails in one line naming the link and its missing target, exit 4; the "
                   "other logs' tables are written (it was skipped silently)")
def test_a_dangling_symlink_is_named(make_run, tmp_path):  # noqa: F811
    run = make_run(LogSpec(n_steps=6, demo_id="a"), LogSpec(n_steps=6, demo_id="b"))
    (run / C.LOGS_DIR / "c.mcap").symlink_to(tmp_path / "gone.mcap")
    result = _invoke("featurize", run)
    assert result.exit_code == BATCH_FAILED_EXIT
    line = _one_line(result)
    assert "c.mcap" in line and "gone.mcap" in line and "does not exist" in line
    assert _tables(run) == ["a.parquet", "b.parquet"]


@pytest.mark.fault("the same log given twice under two names (--logs)",
                   "one demonstration: the second is left out in one line naming the first, "
                   "exit 4 (it became two demonstrations)")
def test_the_same_log_twice_is_one_demonstration(make_run, tmp_path):  # noqa: F811
    run = make_run(LogSpec(n_steps=6, demo_id="a"), LogSpec(n_steps=6, demo_id="b"))
    copy = tmp_path / "elsewhere" / "x.mcap"
    copy.parent.mkdir()
    shutil.copy(run / C.LOGS_DIR / "a.mcap", copy)
    result = _invoke("featurize", run, "--logs", copy)
    assert result.exit_code == BATCH_FAILED_EXIT
    line = _one_line(result)
    assert "x.mcap" in line and "the same log as" in line and "a.mcap" in line
    assert _tables(run) == ["a.parquet", "b.parquet"]

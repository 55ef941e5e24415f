"""report with segments="phases": the tables given phase labels, the real select stage on the
phase level, then the report; its trends and policies are the level's skills."""

from __future__ import annotations

import shutil

import polars as pl
import pytest

from sas_pipe.artifacts.selection import load_phase_level
from sas_pipe.errors import InputFileError, RunDirError
from sas_pipe.report import recording as R
from sas_pipe.report.readback import read_recording
from tests.report.conftest import DEMOS

PHASES = {0: "x.p", 1: "x.p", 2: "x.q", 3: "x.q", 4: "y.r", 5: "y.r"}   # by segment_index


def _relabel(path):
    """Phase labels that group the recorded segments two by two (x.p, x.q, y.r: each at least
    the level's 10 steps, so none joins), written back with the table's own metadata."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    df = pl.from_arrow(table).with_columns(
        phase=pl.col("segment_index").replace_strict(PHASES, return_dtype=pl.String))
    df = df.with_columns(phase_index=pl.col("phase").replace_strict(
        {"x.p": 0, "x.q": 1, "y.r": 2}, return_dtype=pl.Int32))
    pq.write_table(df.to_arrow().replace_schema_metadata(table.schema.metadata), path)


@pytest.fixture(scope="module")
def phase_run(unreported_run, tmp_path_factory):
    from sas_pipe.engine import EngineConfig
    from sas_pipe.model.config import SelectConfig
    from sas_pipe.report.config import ReportConfig
    from sas_pipe.report.stage import report
    from sas_pipe.select.stage import select

    run = tmp_path_factory.mktemp("phases") / "run"
    shutil.copytree(unreported_run, run)
    shutil.rmtree(run / "selection")
    for path in sorted((run / "features").glob("*.parquet")):
        _relabel(path)
    # motor_coverage off: the synthetic logs drive base and arm at once (test_end_to_end)
    select(run, SelectConfig(n_rbf=40, segments="phases", trends=True, motor_coverage=False),
           EngineConfig(progress=False))
    shown = DEMOS[1].demo_id
    return run, report(run, ReportConfig(demo_id=shown, segments="phases",
                                                figures=False))


def test_trends_and_policies_are_the_phase_level_skills(phase_run):
    run, result = phase_run
    assert load_phase_level(run).names == ("x.p", "x.q", "y.r")
    rec = read_recording(result.recording)
    trend_skills = {e.split("/")[2] for e in rec.rows if e.startswith(R.TRENDS_ROOT + "/")}
    assert trend_skills == {"x.p", "x.q", "y.r"}
    policies = {e.split("/")[2] for e in rec.rows if e.startswith(R.POLICY_ROOT + "/")}
    assert policies == {"x.p", "x.q", "y.r"}


def test_the_recorded_level_is_refused_on_a_phase_selection(phase_run):
    from sas_pipe.report.config import ReportConfig
    from sas_pipe.report.stage import report

    run, _ = phase_run
    with pytest.raises(RunDirError, match="report --segments phases"):
        report(run, ReportConfig(segments="recorded", figures=False))


def test_a_table_without_phase_labels_is_refused_in_one_line(tmp_path):
    from sas_pipe.artifacts.feature_table import with_phase_skills
    from sas_pipe.model.phases import PhaseLevel

    level = PhaseLevel((("one.a", ("one.a",), 0),))
    df = pl.DataFrame({"step": [0, 1], "segment": ["one", "one"], "phase": ["one.a", None]})
    with pytest.raises(InputFileError, match="rows without phase labels"):
        with_phase_skills(df, level, tmp_path / "t.parquet")
    with pytest.raises(InputFileError, match="select again"):
        with_phase_skills(df.with_columns(phase=pl.lit("two.a")), level, tmp_path / "t.parquet")
    got = with_phase_skills(df.with_columns(phase=pl.lit("one.a")), level, tmp_path / "t.parquet")
    assert got["segment"].to_list() == ["one.a", "one.a"] and got["segment_index"].to_list() == [0, 0]

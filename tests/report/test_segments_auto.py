"""report with segments="auto": the real segment and select stages on the tiny synthetic run,
then the report; the detected boundaries are drawn against the recorded ones."""

from __future__ import annotations

import shutil

import numpy as np
import polars as pl
import pytest

from sas_pipe.errors import RunDirError
from sas_pipe.report import recording as R
from sas_pipe.report.boundaries import read_boundaries
from sas_pipe.report.readback import blueprint_views, component_values, read_recording
from tests.report.conftest import DEMOS


@pytest.fixture(scope="module")
def auto_run(unreported_run, tmp_path_factory):
    from sas_pipe.engine import EngineConfig
    from sas_pipe.model.config import SelectConfig
    from sas_pipe.report.config import ReportConfig
    from sas_pipe.report.stage import report
    from sas_pipe.segment.config import SegmentConfig
    from sas_pipe.segment.stage import segment
    from sas_pipe.select.stage import select

    run = tmp_path_factory.mktemp("auto") / "run"
    shutil.copytree(unreported_run, run)
    quiet = EngineConfig(progress=False)
    segs = segment(run, SegmentConfig(min_segment_steps=5), quiet).segments
    select(run, SelectConfig(n_rbf=40, segments="auto", trends=True), quiet)
    shown = DEMOS[1].demo_id
    return run, segs, report(run, ReportConfig(demo_id=shown, segments="auto"))


def test_figure_and_timeline_show_detected_against_recorded(auto_run):
    run, segs, result = auto_run
    names = [p.name for p in result.figures]
    assert "segments.png" in names
    assert (run / "report" / "figures" / "segments.png").stat().st_size > 1000
    mine = segs.filter(pl.col("demo_id") == result.demo_id).sort("start_step")
    texts = component_values(result.recording, R.DETECTED_ENTITY, "TextDocument:text")
    assert len(texts) == mine.height
    texts = [t[0] if isinstance(t, list) else t for t in texts]   # one text per row
    assert [t.split("\n")[0] for t in texts] == [f"## {s}" for s in mine["skill"]]
    # the detected segment number steps up at each detected start, one value per step
    detected = component_values(result.recording, f"{R.BOUNDARIES_ROOT}/detected",
                                "Scalars:scalars")
    table = pl.read_parquet(run / "features" / f"{result.demo_id}.parquet").sort("t")
    assert len(detected) == table.height
    steps = table["step"].to_numpy()
    rises = steps[1:][np.diff(np.ravel(detected)) > 0]
    assert rises.tolist() == mine["start_step"].to_list()[1:]
    recorded = np.ravel(component_values(result.recording, f"{R.BOUNDARIES_ROOT}/recorded",
                                         "Scalars:scalars"))
    labels = table["segment_index"].to_numpy()
    assert steps[1:][np.diff(recorded) > 0].tolist() == steps[1:][np.diff(labels) != 0].tolist()
    origins = {v[2] for v in blueprint_views(result.recording)}
    assert {R.DETECTED_ENTITY, R.BOUNDARIES_ROOT} <= origins


def test_trends_are_the_detected_skills(auto_run):
    _, segs, result = auto_run
    rec = read_recording(result.recording)
    trend_segments = {e.split("/")[2] for e in rec.rows if e.startswith(R.TRENDS_ROOT + "/")}
    assert trend_segments and trend_segments <= set(segs["skill"])


def test_read_boundaries_pairs_every_demonstration(auto_run):
    run, segs, _ = auto_run
    tables = sorted((run / "features").glob("*.parquet"))
    got = read_boundaries(tables, segs)
    assert [b.demo_id for b in got] == [d.demo_id for d in DEMOS]
    for b in got:
        mine = segs.filter(pl.col("demo_id") == b.demo_id).sort("start_step")
        assert b.detected_starts == mine["start_step"].to_list()[1:]
        assert [s.name for s in b.recorded] == list(dict.fromkeys(
            pl.read_parquet(run / "features" / f"{b.demo_id}.parquet").sort("step")["segment"]))
    # a demonstration segments.parquet does not hold is left out
    assert [b.demo_id for b in read_boundaries(tables, segs.filter(
        pl.col("demo_id") == DEMOS[0].demo_id))] == [DEMOS[0].demo_id]


@pytest.mark.parametrize("asked", ["recorded", "auto"])
def test_a_selection_made_on_other_segments_is_one_line(auto_run, unreported_run, asked,
                                                        tmp_path):
    from sas_pipe.report.config import ReportConfig
    from sas_pipe.report.stage import report

    run = auto_run[0] if asked == "recorded" else unreported_run
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    with pytest.raises(RunDirError) as err:
        report(copy, ReportConfig(segments=asked, figures=False))
    msg = str(err.value)
    assert "\n" not in msg and f"not the {asked} ones" in msg and "--segments" in msg


def test_segments_changed_since_the_selection_is_one_line(auto_run, tmp_path):
    from sas_pipe.report.config import ReportConfig
    from sas_pipe.report.stage import report

    copy = tmp_path / "run"
    shutil.copytree(auto_run[0], copy)
    path = copy / "segmentation" / "segments.parquet"
    pl.read_parquet(path).with_columns(pl.col("log_evidence") + 1.0).write_parquet(path)
    with pytest.raises(RunDirError) as err:
        report(copy, ReportConfig(segments="auto", figures=False))
    assert "\n" not in str(err.value) and "changed since the selection" in str(err.value)

"""report and export on a recorded Panda run, with no option naming the robot: both take its
facts from the run's robot (the log's metadata, the record manifest), none from Spangle's.

Two short demonstrations are recorded, featurized and selected with the stages' defaults
(a small RBF budget, no bootstrap); the recording draws the Panda's frames, its camera under
its optical frame and the frames' labels in its library's blob colours, and no sonar; the
dataset carries the Panda's streams, task and name, and its skill columns (from the
std_msgs/String labels) are the feature table's row for row."""

from __future__ import annotations

import json

import polars as pl
import pyarrow.parquet as pq
import pytest

from sas_pipe.engine import EngineConfig
from sas_pipe.export import ExportConfig, export
from sas_pipe.featurize.stage import featurize
from sas_pipe.logs import open_log
from sas_pipe.model.config import SelectConfig
from sas_pipe.record.stage import record
from sas_pipe.report.config import ReportConfig
from sas_pipe.report.readback import component_values, read_recording
from sas_pipe.report.stage import report
from sas_pipe.robot.panda import constants as K
from sas_pipe.robot.registry import ROBOTS
from sas_pipe.select.stage import select

SEED = 4
DEMOS = 2
PANDA = ROBOTS["panda"]
ONE = EngineConfig(workers=1, progress=False)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    run = tmp_path_factory.mktemp("panda_report") / "run"
    assert record(run, robot="panda", demos=DEMOS, seed=SEED, engine=ONE).succeeded == DEMOS
    featurize(run, engine=ONE)
    select(run, SelectConfig(n_rbf=20, bootstrap_draws=0, heldout_folds=DEMOS,
                             learning_curve=False), ONE)
    return run


def demo_log(run):
    return run / "logs" / f"demo-{SEED:06d}.mcap"


def rgba(rgb):
    """A Rerun colour (0xRRGGBBAA) of an RGB in 0..1."""
    r, g, b = (round(255 * c) for c in rgb)
    return (r << 24) | (g << 16) | (b << 8) | 255


def test_report_draws_the_pandas_frames_camera_and_colours(run):
    result = report(run, ReportConfig(figures=False))
    rrd = result.recording
    contents = read_recording(rrd)
    with open_log(demo_log(run)) as log:
        images = log.counts[K.TOPIC_CAMERA_IMAGE]
        tf = log.counts["/tf"]
    for frame in (K.FRAME_BASE, K.FRAME_HAND, K.FRAME_PUCK, K.FRAME_TARGET):
        assert contents.rows[f"/world/{frame}"] == tf
    # the camera sits under its optical frame (the CameraInfo's), one image per message
    assert contents.rows[f"/world/{K.FRAME_CAMERA}/image"] == images
    assert not [e for e in contents.rows if e.endswith("/sonar")]
    # each object's label takes its blob colour from the Panda's library; the base is grey
    colours = PANDA.blob_colours()
    for frame, binding in PANDA.frame_blobs.items():
        got = component_values(rrd, f"/world/{frame}/label", "Points3D:colors", static=True)
        assert got == [[rgba(colours[binding])]]
    base = component_values(rrd, f"/world/{K.FRAME_BASE}/label", "Points3D:colors", static=True)
    assert base == [[rgba((90 / 255,) * 3)]]
    texts = component_values(rrd, "/segment", "TextDocument:text")
    assert [t[0].split("\n")[0] for t in texts] == [f"## {s}" for s in K.SKILLS]
    assert all(f"of {len(K.SKILLS)}," in t[0] for t in texts)


def test_report_refuses_a_camera_the_robot_lacks(run):
    from sas_pipe.errors import ConfigError

    with pytest.raises(ConfigError, match="'panda''s cameras \\(overhead\\)"):
        report(run, ReportConfig(figures=False, blob_camera="left"), force=True)


def test_export_takes_the_pandas_streams_task_and_name(run, tmp_path):
    summary = export(run, tmp_path / "ds")
    assert summary.episodes == DEMOS
    info = json.loads((tmp_path / "ds" / "meta" / "info.json").read_text())
    assert info["robot_type"] == "panda"
    assert info["sas_pipe"]["topics"] == dict(PANDA.streams)
    assert "observation.images.overhead" in info["features"]
    assert info["features"]["observation.images.overhead"]["shape"] == [
        K.CAMERA_HEIGHT_PX, K.CAMERA_WIDTH_PX, 3]
    tasks = pq.read_table(tmp_path / "ds" / "meta" / "tasks.parquet").to_pylist()
    assert [t["task"] for t in tasks] == [PANDA.task]
    data = pl.concat([pl.read_parquet(p) for p in sorted((tmp_path / "ds" / "data").rglob(
        "*.parquet"))])
    features = pl.concat([pl.read_parquet(p) for p in sorted((run / "features").glob(
        "*.parquet"))])
    # one frame per control step, with the skill columns featurize gives the same labels
    assert data.height == features.height
    assert data["segment"].to_list() == features["segment"].to_list()
    assert data["segment_index"].to_list() == features["segment_index"].to_list()
    # a stream given its own topic keeps it; the task and robot_type given keep theirs
    cfg = ExportConfig(task="push it", robot_type="franka",
                       topics={"joint_states": K.TOPIC_JOINT_STATES})
    export(run, tmp_path / "given", cfg)
    info = json.loads((tmp_path / "given" / "meta" / "info.json").read_text())
    assert info["robot_type"] == "franka" and info["sas_pipe"]["topics"] == dict(PANDA.streams)
    tasks = pq.read_table(tmp_path / "given" / "meta" / "tasks.parquet").to_pylist()
    assert [t["task"] for t in tasks] == ["push it"]

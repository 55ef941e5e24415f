"""The recording: Rerun's CLI accepts it, and Rerun's own reader finds every entity with the
number of rows the inputs imply, and the values drawn match the inputs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from sas_pipe import constants as C
from sas_pipe.report import recording as R
from sas_pipe.report.readback import component_values, read_recording
from sas_pipe.robot.spangle import constants as SC
from tests.report.conftest import DEMOS

SHOWN = DEMOS[0]  # report() shows the first demonstration by default
RERUN = Path(sys.executable).with_name("rerun")
SONAR = f"/world/{SC.FRAME_BASE}/sonar"   # the sonar ring, under the robot's base frame


@pytest.fixture(scope="module")
def contents(reported_run):
    return read_recording(reported_run[1].recording)


def test_rerun_verify_accepts_the_recording(reported_run):
    out = subprocess.run([str(RERUN), "rrd", "verify", str(reported_run[1].recording)],
                         check=False, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "verified without error" in out.stdout + out.stderr


def test_one_blueprint_and_the_application(contents):
    assert contents.blueprints == 1
    assert contents.application_id == R.APPLICATION_ID


def test_demonstration_entities_have_one_row_per_message(contents):
    n, frames = SHOWN.n_steps, SHOWN.n_frames
    for side, frame in (("left", SC.FRAME_CAMERA_LEFT), ("right", SC.FRAME_CAMERA_RIGHT)):
        assert contents.rows[f"/world/{frame}/image"] == frames
        assert "EncodedImage:blob" in contents.components[f"/world/{frame}/image"]
    # boxes: the detector, one row per frame of each camera; the feature table's centroids,
    # one row per control step, on the camera the blob program read (left)
    assert contents.rows[f"/world/{SC.FRAME_CAMERA_LEFT}/{R.BLOBS}"] == frames
    assert contents.rows[f"/world/{SC.FRAME_CAMERA_RIGHT}/{R.BLOBS}"] == frames
    assert contents.rows[f"/world/{SC.FRAME_CAMERA_LEFT}/{R.BLOB_FEATURES}"] == n
    assert f"/world/{SC.FRAME_CAMERA_RIGHT}/{R.BLOB_FEATURES}" not in contents.rows
    assert contents.rows[SONAR] == n
    for frame in (SC.FRAME_BASE, SC.FRAME_DOOR, SC.FRAME_HANDLE, SC.FRAME_WRIST):
        assert contents.rows[f"/world/{frame}"] == n
        assert "Transform3D:translation" in contents.components[f"/world/{frame}"]
    assert contents.static[R.PATH_ENTITY] == 1
    assert contents.rows[R.SEGMENT_ENTITY] == len(SC.SEGMENTS)
    assert contents.static[R.SUMMARY_ENTITY] == 1
    assert {"sim_time"} == contents.timelines[SONAR]


def test_trend_rows_cover_every_step_and_align_with_the_demo(reported_run, contents):
    run_dir = reported_run[0]
    trends = pl.read_parquet(run_dir / C.SELECTION_DIR / "trends.parquet")
    for (seg, name), g in trends.group_by(["segment", "abstraction"]):
        entity = R.trend_entity(seg, name)
        assert contents.rows[entity] == g.height
        on_demo = component_values(reported_run[1].recording, entity, "Scalars:scalars")
        assert len(on_demo) == SHOWN.steps_in(seg)  # the rest only on segment_step
        expect = g.sort("step")["error"].to_numpy()[: len(on_demo)]
        np.testing.assert_allclose(np.concatenate(on_demo), expect, rtol=1e-12)


def test_the_chosen_trend_stands_out(reported_run):
    table = pl.read_parquet(reported_run[0] / C.SELECTION_DIR / "selection.parquet")
    for r in table.iter_rows(named=True):
        entity = R.trend_entity(r["segment"], r["abstraction"])
        names = component_values(reported_run[1].recording, entity, "SeriesLines:names",
                                 static=True)
        widths = component_values(reported_run[1].recording, entity, "SeriesLines:widths",
                                  static=True)
        assert ("(chosen)" in names[0][0]) == r["selected"]
        assert (widths[0][0] > 3) == r["selected"]


def test_policy_rows_for_every_motor_variable_of_the_chosen_space(reported_run, contents):
    table = pl.read_parquet(reported_run[0] / C.SELECTION_DIR / "selection.parquet")
    chosen = table.filter(pl.col("selected"))
    assert chosen.height == len(SC.SEGMENTS)
    for r in chosen.iter_rows(named=True):
        n_vars = {"navigation": 2, "arm": 5}[r["motor"]]
        entities = [e for e in contents.rows
                    if e.startswith(f"{R.POLICY_ROOT}/{r['segment']}/")]
        assert len(entities) == 2 * n_vars
        for e in entities:
            assert contents.rows[e] == SHOWN.steps_in(r["segment"])


def test_demonstrated_action_is_the_feature_table(reported_run):
    run_dir, result = reported_run
    frame = pl.read_parquet(run_dir / C.FEATURES_DIR / f"{SHOWN.demo_id}.parquet")
    seg = frame.filter(pl.col("segment") == "approach").sort("step")
    got = component_values(result.recording,
                           R.policy_entity("approach", "a.navigation.speed", "demonstrated"),
                           "Scalars:scalars")
    np.testing.assert_allclose(np.concatenate(got), seg["a.navigation.speed"].to_numpy())


def test_blob_boxes_are_the_rectangles_drawn(reported_run):
    """Step 0: the door fills x 40..69, y 10..69 in the left image and sits 10 px left in the
    right one: centre (55, 40) / (45, 40), half size (15, 30) in both."""
    rec = reported_run[1].recording
    left = f"/world/{SC.FRAME_CAMERA_LEFT}/{R.BLOBS}"
    right = f"/world/{SC.FRAME_CAMERA_RIGHT}/{R.BLOBS}"
    for entity, cx in ((left, 55.0), (right, 45.0)):
        labels = component_values(rec, entity, "Boxes2D:labels")[0]
        centers = component_values(rec, entity, "Boxes2D:centers")[0]
        halves = component_values(rec, entity, "Boxes2D:half_sizes")[0]
        door = labels.index("door")
        np.testing.assert_allclose(centers[door], [cx, 40.0], atol=1e-9)
        np.testing.assert_allclose(halves[door], [15.0, 30.0], atol=1e-9)
        assert "wrist" not in labels  # the wrist marker shows only in the arm segments
    # the feature table's centroid of a filled rectangle is its centre
    feats = f"/world/{SC.FRAME_CAMERA_LEFT}/{R.BLOB_FEATURES}"
    labels = component_values(rec, feats, "Points2D:labels")[0]
    points = component_values(rec, feats, "Points2D:positions")[0]
    np.testing.assert_allclose(points[labels.index("door (features)")], [55.0, 40.0], atol=1e-9)


def test_sonar_vectors_point_where_the_ranges_say():
    import tempfile

    from sas_pipe.report.demo_log import read_demo_log_file
    from sas_pipe.robot.spangle.testing.report_log import DemoSpec, base_x, write_log

    with tempfile.TemporaryDirectory() as d:
        demo = read_demo_log_file(write_log(Path(d) / "x.mcap", DemoSpec(n_steps=6)))
    vec, echo = R.sonar_vectors(demo)
    assert vec.shape == (6, SC.SONAR_COUNT, 3)
    np.testing.assert_allclose(vec[2, 0], [3.0 - base_x(2), 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(vec[0, 6], [0.0, 1.5, 0.0], atol=1e-6)  # 90 degrees CCW: +y
    assert not echo[0, 12]  # no echo: drawn at the maximum range, flagged
    np.testing.assert_allclose(np.linalg.norm(vec[0, 12]), SC.SONAR_MAX_RANGE_M)


def test_same_inputs_give_the_same_recording(reported_run, tmp_path):
    """Same content written twice: `rerun rrd compare` finds the same data."""
    from sas_pipe.report.assemble import assemble
    from sas_pipe.report.demo_log import read_demo_log_file
    from sas_pipe.report.features import blob_boxes, read_features
    from sas_pipe.report.selection import load_selection_outputs

    run_dir = reported_run[0]
    features = read_features(run_dir / C.FEATURES_DIR / f"{SHOWN.demo_id}.parquet")
    demo = read_demo_log_file(run_dir / C.LOGS_DIR / f"{SHOWN.demo_id}.mcap")
    content = assemble(features, load_selection_outputs(run_dir), demo_id=SHOWN.demo_id,
                       run_dir=str(run_dir))
    boxes = {"left": blob_boxes(features, 160, 120)}
    a = R.write_recording(tmp_path / "a.rrd", demo, boxes, content, boxes)
    b = R.write_recording(tmp_path / "b.rrd", demo, boxes, content, boxes)
    out = subprocess.run([str(RERUN), "rrd", "compare", str(a), str(b)], check=False,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]


def _chunks(path: Path) -> list[tuple[str, bool, dict]]:
    """The recording's chunks in file order, decoded (entity, static, columns), row ids left
    out: they are minted from the clock, as Rerun's own comparison knows."""
    from rerun.chunk import RrdReader

    out = []
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        out.append((chunk.entity_path, chunk.is_static,
                     {n: batch.column(n).to_pylist() for n in batch.schema.names
                      if not n.startswith("rerun.controls.")}))
    return out


def test_two_processes_with_other_hash_seeds_write_the_same_recording(unreported_run,
                                                                      tmp_path):
    """`sas-pipe report` run twice on the same run, in two processes with different
    PYTHONHASHSEED values: the two recordings are equal, chunk for chunk in file order
    (`rerun rrd compare` without --unordered, or, without the CLI, their decoded chunks)."""
    import os
    import shutil

    run = tmp_path / "run"
    shutil.copytree(unreported_run, run)
    saved = []
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        out = subprocess.run([sys.executable, "-c", "from sas_pipe.cli import main; main()",
                              "report", str(run), "--no-figures"], env=env, check=False,
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        saved.append(shutil.copy(run / "report" / "report.rrd", tmp_path / f"seed{seed}.rrd"))
    a, b = map(Path, saved)
    if RERUN.exists():
        subprocess.run([str(RERUN), "analytics", "disable"], check=False, capture_output=True,
                       timeout=60)
        out = subprocess.run([str(RERUN), "rrd", "compare", str(a), str(b)], check=False,
                             capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, (out.stdout + out.stderr)[-2000:]
    else:
        assert _chunks(a) == _chunks(b)


def test_blueprint_has_the_views(reported_run):
    from sas_pipe.report.readback import blueprint_views

    views = blueprint_views(reported_run[1].recording)
    by_origin = {origin: kind for kind, _, origin in views}
    assert by_origin[f"/world/{SC.FRAME_CAMERA_LEFT}"] == "2D"
    assert by_origin[f"/world/{SC.FRAME_CAMERA_RIGHT}"] == "2D"
    assert by_origin["/world"] == "3D"
    assert by_origin[R.SEGMENT_ENTITY] == "TextDocument"
    assert by_origin[R.SUMMARY_ENTITY] == "TextDocument"
    for seg in SC.SEGMENTS:
        assert by_origin[f"{R.TRENDS_ROOT}/{seg}"] == "TimeSeries"
    policy_views = [o for o in by_origin if o.startswith(R.POLICY_ROOT + "/")]
    # chosen spaces in the fixture: navigation (2 variables) x 3 segments, arm (5) x 3
    assert len(policy_views) == 3 * 2 + 3 * 5


def test_excess_trends_are_errors_minus_the_lowest_eligible(reported_run):
    import polars as pl

    run_dir, result = reported_run
    table = pl.read_parquet(run_dir / C.SELECTION_DIR / "selection.parquet")
    trends = pl.read_parquet(run_dir / C.SELECTION_DIR / "trends.parquet")
    seg = "grasp"
    rows = table.filter((pl.col("segment") == seg) & pl.col("eligible"))
    eligible = rows["abstraction"].to_list()
    floor = (trends.filter((pl.col("segment") == seg) & pl.col("abstraction").is_in(eligible))
             .group_by("step").agg(pl.col("error").min().alias("floor")))
    for name in table.filter(pl.col("segment") == seg)["abstraction"]:
        got = np.concatenate(component_values(
            result.recording, R.trend_entity(seg, name, R.EXCESS_ROOT), "Scalars:scalars"))
        want = (trends.filter((pl.col("segment") == seg) & (pl.col("abstraction") == name))
                .join(floor, on="step").sort("step")
                .select(pl.col("error") - pl.col("floor"))).to_series().to_numpy()
        np.testing.assert_allclose(got, want[: len(got)], rtol=1e-12, atol=1e-6)


def test_a_log_without_cameras_or_sonar_still_records(reported_run, tmp_path):
    """record --config cameras=false: no images, no boxes; the rest of the report is there."""
    import dataclasses

    from sas_pipe.report.assemble import assemble
    from sas_pipe.report.demo_log import read_demo_log_file
    from sas_pipe.report.features import read_features
    from sas_pipe.report.readback import blueprint_views
    from sas_pipe.report.selection import load_selection_outputs

    run_dir = reported_run[0]
    features = read_features(run_dir / C.FEATURES_DIR / f"{SHOWN.demo_id}.parquet")
    demo = dataclasses.replace(read_demo_log_file(run_dir / C.LOGS_DIR / f"{SHOWN.demo_id}.mcap"),
                               cameras={}, sonar=None, attachments={})
    content = assemble(features, load_selection_outputs(run_dir), demo_id=SHOWN.demo_id,
                       run_dir=str(run_dir))
    path = R.write_recording(tmp_path / "r.rrd", demo, {}, content)
    out = subprocess.run([str(RERUN), "rrd", "verify", str(path)], check=False,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    rows = read_recording(path).rows
    assert not [e for e in rows if e.endswith("/image") or e == SONAR]
    assert rows[R.SEGMENT_ENTITY] == len(SC.SEGMENTS)
    assert not [v for v in blueprint_views(path) if v[0] == "2D"]

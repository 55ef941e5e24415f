"""export --format lerobot and featurize --logs DATASET: the layout written, the round trip
(export, read back: the same feature tables and the same selection), bad inputs refused.

The independent checks (lerobot-doctor, LeRobot's own LeRobotDataset) need torch and stay out
of the suite: studies/lerobot_roundtrip runs them.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.cli import main
from sas_pipe.engine import EngineConfig
from sas_pipe.errors import ConfigError, InputFileError, OutputWriteError
from sas_pipe.export import ExportConfig, export
from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.featurize.stage import featurize
from sas_pipe.logs import collect, open_log
from sas_pipe.logs import lerobot as L
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing import featurize_log as synthlog
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec
from sas_pipe.testing import runs

ALL = FeaturizeConfig(all_programs=True)
ONE = EngineConfig(workers=1, progress=False)


@pytest.fixture
def run(tmp_path) -> Path:
    """Three synthetic demonstrations of different lengths."""
    return runs.make_run(tmp_path / "run", logs=[LogSpec(n_steps=n, demo_id=f"demo_{i:04d}")
                                                 for i, n in enumerate((14, 12, 16))])


def tables(run_dir: Path) -> dict[str, pl.DataFrame]:
    return {p.stem: pl.read_parquet(p) for p in sorted((run_dir / "features").glob("*.parquet"))}


def test_layout_is_lerobot_v3(run, tmp_path):
    out = tmp_path / "ds"
    summary = export(run, out)
    assert (summary.episodes, summary.frames) == (3, 42)
    info = json.loads((out / L.INFO_PATH).read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 20
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (3, 42, 1)
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    feats = info["features"]
    assert feats["observation.state"]["names"] == [*SC.WHEEL_JOINTS, *SC.ARM_JOINTS,
                                                   SC.WRIST_JOINT, *SC.FINGER_JOINTS]
    assert feats["observation.images.left"] == {"dtype": "image", "shape": [120, 160, 3],
                                                "names": ["height", "width", "channels"]}
    assert "observation.images.right" in feats and feats["observation.sonar"]["shape"] == [24]
    assert feats["action"]["names"][:6] == [f"cmd_vel.{f}" for f in L.TWIST_FIELDS]
    assert "arm.gripper.position" in feats["action"]["names"]
    data = pq.read_table(out / "data/chunk-000/file-000.parquet")
    assert data.column_names == list(feats)
    assert data["index"].to_pylist() == list(range(42))
    assert data["episode_index"].to_pylist() == [0] * 14 + [1] * 12 + [2] * 16
    assert data["frame_index"].to_pylist()[:14] == list(range(14))
    assert data["timestamp"].to_pylist()[:3] == pytest.approx([0.0, 0.05, 0.1])
    # the segment labels per frame, as the log's Segment messages had them
    assert data["segment_index"].to_pylist()[:14] == [synthlog.segment_of(i, 14)
                                                      for i in range(14)]
    assert data["segment"].to_pylist()[13] == SC.SEGMENTS[synthlog.segment_of(13, 14)]
    # images: the log's PNG bytes, held on the frames without a camera message
    with open_log(run / "logs" / "demo_0000.mcap") as log:
        pngs = [bytes(m.data) for t, _, m in
                log.messages([SC.TOPIC_CAMERA_LEFT_IMAGE])]
    left = [c["bytes"] for c in data["observation.images.left"].to_pylist()[:14]]
    assert left[0::2] == pngs and left[1::2] == pngs
    eps = pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(e["demo_id"], e["length"], e["dataset_from_index"], e["dataset_to_index"])
            for e in eps] == [("demo_0000", 14, 0, 14), ("demo_0001", 12, 14, 26),
                              ("demo_0002", 16, 26, 42)]
    tasks = pq.read_table(out / L.TASKS_PATH)
    assert tasks.to_pylist() == [{"task_index": 0, "task": ExportConfig().task}]
    stats = json.loads((out / L.STATS_PATH).read_text())
    state = np.asarray(data["observation.state"].to_pylist())
    assert stats["observation.state"]["mean"] == pytest.approx(state.mean(axis=0).tolist())
    assert stats["observation.state"]["count"] == [42]


def test_round_trip_gives_the_same_tables(run, tmp_path):
    featurize(run, ALL, ONE)
    out = tmp_path / "ds"
    export(run, out)
    back = tmp_path / "back"
    back.mkdir()
    summary = featurize(back, ALL, ONE, logs=[out])
    assert summary.written == 3
    original, read = tables(run), tables(back)
    assert list(read) == list(original)
    for demo, frame in original.items():
        assert read[demo].equals(frame, null_equal=True), demo
        ranges = [pq.read_metadata(d / "features" / f"{demo}.parquet").metadata[
            C.RANGES_METADATA_KEY.encode()] for d in (run, back)]
        assert ranges[0] == ranges[1]
    # the second featurize of the same dataset finds every table up to date
    again = featurize(back, ALL, ONE, logs=[out])
    assert (again.written, again.up_to_date) == (0, 3)


def test_round_trip_gives_the_same_selection(tmp_path):
    from sas_pipe.select import SelectConfig, select

    specs = [LogSpec(n_steps=60, demo_id=f"demo_{i:04d}") for i in range(3)]
    run_dir = runs.make_run(tmp_path / "run", logs=specs)
    featurize(run_dir, engine=ONE)
    export(run_dir, tmp_path / "ds")
    back = tmp_path / "back"
    back.mkdir()
    featurize(back, engine=ONE, logs=[tmp_path / "ds"])
    cfg = SelectConfig(n_rbf=20, trends=False, bootstrap_draws=20)
    a = select(run_dir, cfg, ONE).selection
    b = select(back, cfg, ONE).selection
    assert a.height > 0
    assert a.equals(b, null_equal=True)


def test_data_files_roll_over_and_read_back(run, tmp_path):
    """Past the size limit each episode starts a new data file; the episodes' metadata points
    at them and reading back finds every frame."""
    featurize(run, ALL, ONE)
    export(run, tmp_path / "ds", ExportConfig(data_file_size_mb=0.001))
    files = sorted((tmp_path / "ds" / "data" / "chunk-000").glob("*.parquet"))
    assert [f.name for f in files] == ["file-000.parquet", "file-001.parquet", "file-002.parquet"]
    eps = pq.read_table(tmp_path / "ds/meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [e["data/file_index"] for e in eps] == [0, 1, 2]
    back = tmp_path / "back"
    back.mkdir()
    featurize(back, ALL, ONE, logs=[tmp_path / "ds"])
    for demo, frame in tables(run).items():
        assert tables(back)[demo].equals(frame, null_equal=True)


def test_video_export_is_lossless_and_reads_back(run, tmp_path):
    """--video: the cameras as FFV1 video, one frame per dataset frame, episodes one after
    another in one file; read back, the same tables (the blobs see the same pixels)."""
    featurize(run, ALL, ONE)
    export(run, tmp_path / "ds", ExportConfig(video=True))
    info = json.loads((tmp_path / "ds" / L.INFO_PATH).read_text())
    left = info["features"]["observation.images.left"]
    assert left["dtype"] == "video" and left["info"]["video.codec"] == "ffv1"
    assert info["video_path"] == L.VIDEO_PATH
    data = pq.read_table(tmp_path / "ds/data/chunk-000/file-000.parquet")
    assert "observation.images.left" not in data.column_names
    eps = pq.read_table(tmp_path / "ds/meta/episodes/chunk-000/file-000.parquet").to_pylist()
    key = "videos/observation.images.left"
    assert [(e[f"{key}/from_timestamp"], e[f"{key}/to_timestamp"]) for e in eps] == [
        pytest.approx((0.0, 0.7)), pytest.approx((0.7, 1.3)), pytest.approx((1.3, 2.1))]
    assert (tmp_path / "ds/videos/observation.images.left/chunk-000/file-000.mp4").is_file()
    back = tmp_path / "back"
    back.mkdir()
    featurize(back, ALL, ONE, logs=[tmp_path / "ds"])
    for demo, frame in tables(run).items():
        assert tables(back)[demo].equals(frame, null_equal=True)


def test_video_needs_a_fixed_rate(tmp_path):
    """A log whose steps are not at k / fps cannot be found by time in a video: refused, and
    the same log exports with images."""
    from sas_pipe.robot.spangle.testing import logwriter

    def steps():   # a step missing: frame 3 is at 0.2 s
        for k in (0, 1, 2, 4, 5, 6):
            yield k, [(SC.TOPIC_JOINT_STATES, synthlog.M.joint_states(
                0.05 * k, synthlog.joint_positions(k)))]

    run_dir = tmp_path / "run"
    (run_dir / "logs").mkdir(parents=True)
    logwriter.write_log(run_dir / "logs" / "d.mcap", steps(), demo_id="d")
    export(run_dir, tmp_path / "images")
    with pytest.raises(InputFileError, match="fixed 20 Hz"):
        export(run_dir, tmp_path / "video", ExportConfig(video=True))


def test_a_dataset_without_sas_pipes_extras_reads_by_the_default_map(run, tmp_path):
    """A dataset as another writer leaves it: no sas_pipe entry in info.json, no log_time_ns,
    no demo_id. The ids come from the dataset's name, the times from `timestamp` (float32),
    and the features equal the logs' (the times to float32's precision)."""
    featurize(run, ALL, ONE)
    export(run, tmp_path / "ds")
    root = tmp_path / "ds"
    info = json.loads((root / L.INFO_PATH).read_text())
    del info[L.INFO_KEY], info["features"][L.LOG_TIME]
    (root / L.INFO_PATH).write_text(json.dumps(info))
    data = root / "data/chunk-000/file-000.parquet"
    pq.write_table(pq.read_table(data).drop_columns([L.LOG_TIME]), data)
    eps = root / "meta/episodes/chunk-000/file-000.parquet"
    pq.write_table(pq.read_table(eps).drop_columns([L.EP_DEMO_ID, L.EP_LOG_METADATA]), eps)
    back = tmp_path / "back"
    back.mkdir()
    featurize(back, ALL, ONE, logs=[root])
    read = tables(back)
    assert list(read) == ["ds-episode-000000", "ds-episode-000001", "ds-episode-000002"]
    for (demo, frame), got in zip(tables(run).items(), read.values()):
        assert got["t"].to_list() == pytest.approx(frame["t"].to_list(), abs=1e-6)
        assert got.drop("demo_id", "t").equals(frame.drop("demo_id", "t"), null_equal=True)


def test_logs_from_elsewhere_and_no_dataset_of_a_dataset(run, tmp_path):
    """--logs adds logs outside RUN/logs/; a LeRobot dataset given as a log is refused."""
    extra = synthlog.write_log(tmp_path / "more" / "demo_0100.mcap",
                               LogSpec(n_steps=10, demo_id="demo_0100"))
    summary = export(run, tmp_path / "ds", logs=[extra])
    assert (summary.episodes, summary.frames) == (4, 52)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputFileError, match="LeRobot dataset"):
        export(tmp_path / "empty", tmp_path / "again", logs=[tmp_path / "ds"])
    assert not (tmp_path / "again").exists()


def test_scan_infinities_round_trip_through_the_echo_column():
    ranges = np.array([1.5, np.inf, 0.3, -np.inf], np.float32)
    finite, echo = L.encode_ranges(ranges, 0.02, 5.0)
    assert np.isfinite(finite).all() and finite.tolist() == pytest.approx([1.5, 5.0, 0.3, 0.02])
    assert echo.tolist() == [L.ECHO, L.NO_ECHO, L.ECHO, L.TOO_CLOSE]
    assert L.scan_ranges(finite, echo).tolist() == ranges.tolist()
    with pytest.raises(ValueError, match="NaN"):
        L.encode_ranges([np.nan], 0.0, 5.0)


def test_dataset_is_one_source_per_episode(run, tmp_path):
    export(run, tmp_path / "ds")
    sources = collect([tmp_path / "ds"])
    assert [(s.episode, s.demo_id) for s in sources] == [
        (0, "demo_0000"), (1, "demo_0001"), (2, "demo_0002")]
    assert len({s.digest for s in sources}) == 3
    # an episode's digest covers its own data file, not the others'
    export(run, tmp_path / "split", ExportConfig(data_file_size_mb=0.001))
    before = [s.digest for s in collect([tmp_path / "split"])]
    other = tmp_path / "split/data/chunk-000/file-002.parquet"
    pq.write_table(pq.read_table(other), other, compression="gzip")   # same rows, other bytes
    after = [s.digest for s in collect([tmp_path / "split"])]
    assert after[:2] == before[:2] and after[2] != before[2]


def test_columns_mapped_by_config(run, tmp_path):
    """The camera input read from the right camera's column gives the right camera's blobs
    (the synthetic right image is the left one mirrored)."""
    featurize(run, ALL.replace(topics={"camera": SC.TOPIC_CAMERA_RIGHT_IMAGE}), ONE)
    export(run, tmp_path / "ds")
    back = tmp_path / "back"
    back.mkdir()
    cfg = ALL.replace(lerobot={"camera": "observation.images.right"})
    featurize(back, cfg, ONE, logs=[tmp_path / "ds"])
    for demo, frame in tables(run).items():
        assert tables(back)[demo].equals(frame, null_equal=True)
    # the dataset's own map reads the left camera: other blobs
    left = tmp_path / "left"
    left.mkdir()
    featurize(left, ALL, ONE, logs=[tmp_path / "ds"])
    assert not tables(left)["demo_0000"].equals(tables(run)["demo_0000"], null_equal=True)


def test_a_dataset_without_labels_reads_with_null_segments(tmp_path):
    run_dir = runs.make_run(tmp_path / "run", logs=[LogSpec(n_steps=10,
                                                            omit=(SC.TOPIC_SEGMENT,))])
    featurize(run_dir, ALL, ONE)
    export(run_dir, tmp_path / "ds")
    assert "segment" not in json.loads((tmp_path / "ds" / L.INFO_PATH).read_text())["features"]
    back = tmp_path / "back"
    back.mkdir()
    summary = featurize(back, ALL, ONE, logs=[tmp_path / "ds"])
    assert summary.unlabelled == ["demo_0000"]
    assert tables(back)["demo_0000"].equals(tables(run_dir)["demo_0000"], null_equal=True)


def test_existing_output_is_refused_and_kept(run, tmp_path):
    out = tmp_path / "ds"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(OutputWriteError, match="overwrite"):
        export(run, out)
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    export(run, out, ExportConfig(overwrite=True))
    assert not (out / "keep.txt").exists() and (out / L.INFO_PATH).is_file()


def test_a_log_that_does_not_fit_writes_nothing(run, tmp_path):
    """A log without joint states fails the export whole: no dataset, no temp left."""
    synthlog.write_log(run / "logs" / "demo_0009.mcap",
                       LogSpec(n_steps=8, demo_id="demo_0009", omit=(SC.TOPIC_JOINT_STATES,)))
    with pytest.raises(InputFileError, match="joint_states"):
        export(run, tmp_path / "ds")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_topic_of_the_wrong_type_is_named(run, tmp_path):
    cfg = ExportConfig(topics={"joint_states": SC.TOPIC_CMD_VEL})
    with pytest.raises(InputFileError, match="joint_states stream needs a sensor_msgs/msg/Joint"):
        export(run, tmp_path / "ds", cfg)
    assert not (tmp_path / "ds").exists()


def test_cli_one_line_error_and_summary(run, tmp_path):
    runner = CliRunner()
    ok = runner.invoke(main, ["export", str(run), "--format", "lerobot", str(tmp_path / "ds")])
    assert ok.exit_code == 0, ok.output
    assert ok.output.startswith("export: 3 episode(s), 42 frames")
    again = runner.invoke(main, ["export", str(run), str(tmp_path / "ds")])
    lines = [x for x in again.output.splitlines() if x.strip()]
    assert again.exit_code != 0 and len(lines) == 1 and lines[0].startswith("error: ")


def test_bad_column_maps_are_refused(run, tmp_path):
    with pytest.raises(ConfigError, match="lerobot.camera.left.*a key among"):
        FeaturizeConfig(lerobot={"camera.left": "observation.images.left"})
    with pytest.raises(ConfigError, match="a number"):
        FeaturizeConfig(lerobot={"sonar.range_max": "far"})
    export(run, tmp_path / "ds")
    back = tmp_path / "back"
    back.mkdir()
    cfg = ALL.replace(lerobot={"arm_command.velocity": "action[arm.{name}.speed]"})
    with pytest.raises(Exception, match=r"no entry of 'action' matches"):
        featurize(back, cfg, ONE, logs=[tmp_path / "ds"])
    assert not list((back / "features").glob("*.parquet"))


@pytest.mark.parametrize("entry, problem", [
    ("camera=observation.state", "a float64 feature, not an image or video"),
    ("sonar.ranges=segment", "a string feature, not numbers"),
    ("cmd_vel.linear.x=action", "selects 16 entries; one number is needed"),
    ("segment.name=segment_index", "a int64 feature, not a string")])
def test_a_column_of_the_wrong_kind_is_named(run, tmp_path, entry, problem):
    export(run, tmp_path / "ds")
    back = tmp_path / "back"
    back.mkdir()
    key, _, spec = entry.partition("=")
    with pytest.raises(Exception, match=re.escape(f"{key} = {spec!r}: {problem}")):
        featurize(back, ALL.replace(lerobot={key: spec}), ONE, logs=[tmp_path / "ds"])


def test_an_episode_whose_frames_are_missing_is_named(run, tmp_path):
    export(run, tmp_path / "ds")
    broken = tmp_path / "broken"
    shutil.copytree(tmp_path / "ds", broken)
    data = broken / "data/chunk-000/file-000.parquet"
    table = pq.read_table(data)
    pq.write_table(table.slice(0, 20), data)   # episode 1 cut short, episode 2 gone
    back = tmp_path / "back"
    back.mkdir()
    with pytest.raises(Exception, match="episode 1 has 6 frames"):
        featurize(back, ALL, ONE, logs=[broken])

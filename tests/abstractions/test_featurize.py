"""The featurize stage over synthetic logs: table contents, metadata, resumption, online parity."""

import io
import json
import math
import os
from pathlib import Path

import duckdb
import polars as pl
import pyarrow.parquet as pq
import pytest

from sas_pipe import constants as C
from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.featurize.stage import featurize, featurize_stream
from sas_pipe.programs.registry import all_programs
from sas_pipe.programs.step import StepFeaturizer
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing import featurize_log as synthlog
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec, write_log
from sas_pipe.robot.spangle.testing.messages import make_reader

ALL = FeaturizeConfig(all_programs=True)


def table(run: Path, demo: str = "demo_0000") -> pl.DataFrame:
    return pl.read_parquet(run / "features" / f"{demo}.parquet")


def test_one_row_per_step_with_key_columns_and_float64_features(make_run):
    run = make_run(LogSpec(n_steps=12))
    summary = featurize(run, ALL)
    assert (summary.written, summary.up_to_date, summary.steps) == (1, 0, 12)
    df = table(run)
    assert df.height == 12
    assert df["step"].to_list() == list(range(12))
    assert df["t"].to_list() == pytest.approx([0.05 * i for i in range(12)])
    assert df["segment_index"].to_list() == [synthlog.segment_of(i, 12) for i in range(12)]
    assert df["segment"].to_list() == [SC.SEGMENTS[synthlog.segment_of(i, 12)] for i in range(12)]
    assert set(df["demo_id"]) == {"demo_0000"}
    schema = df.schema
    assert (schema["demo_id"], schema["step"], schema["t"], schema["segment"],
            schema["segment_index"]) == (pl.String, pl.Int64, pl.Float64, pl.String, pl.Int32)
    features = [c for c in df.columns if c.startswith(("s.", "m.", "a."))]
    assert len(features) == 63 and all(schema[c] == pl.Float64 for c in features)


def check_row(step: int, row: dict) -> None:
    """The features of `step` of a synthetic log, against the closed forms the log was drawn
    from (sas_pipe.robot.spangle.testing.featurize_log): an independent computation, not the featurizer."""
    q = synthlog.joint_positions(step)
    assert row["s.arm.q3"] == q["wrist_roll"] and row["s.grasped_arm.q1"] == q["shoulder_pitch"]
    # motor programs: m = the previous step's command (0 before the first), a = the change
    u = synthlog.arm_command(step)
    u0 = synthlog.arm_command(step - 1) if step else dict.fromkeys(u, 0.0)
    assert row["m.arm.q2"] == u0["elbow_pitch"]
    assert row["a.arm.q2"] == pytest.approx(u["elbow_pitch"] - u0["elbow_pitch"])
    g, g0 = synthlog.gripper_setpoint(step), synthlog.gripper_setpoint(step - 1) * (step > 0)
    assert row["m.arm.gripper"] == g0 and row["a.arm.gripper"] == pytest.approx(g - g0)
    speed0 = 0.3 - 0.01 * (step - 1) if step else 0.0
    assert row["m.navigation.speed"] == pytest.approx(speed0)
    assert row["m.navigation.speed"] + row["a.navigation.speed"] == pytest.approx(
        0.3 - 0.01 * step)
    # Camera frames exist on even steps only; odd steps keep the previous frame.
    frame = step - step % 2
    x, _, w, h = synthlog.door_rect(frame)
    assert row["s.blob.door.x"] == pytest.approx((x + w / 2) / synthlog.W)
    assert row["s.blob.door.h"] == pytest.approx(h / synthlog.H)
    # The wrist marker is drawn in frames 0..6 only: null from step 8 on.
    assert (row["s.blob.wrist.x"] is None) == (step >= 8)
    assert (row["s.blob_distance.handle_wrist.dx"] is None) == (step >= 8)
    # The doorway between sonars 0 and 3 (the wall is at 2 m).
    assert row["s.sonar_hole.angle_center"] == pytest.approx(1.5 * 2 * math.pi / 24)
    assert row["s.sonar_object.dist_center"] == pytest.approx(1.0 + 0.01 * step, abs=1e-6)


def test_values_follow_the_log_and_the_latest_camera_frame(make_run):
    run = make_run(LogSpec(n_steps=12))
    featurize(run, ALL)
    for step, row in enumerate(table(run).iter_rows(named=True)):
        check_row(step, row)


def test_tables_open_in_pyarrow_and_duckdb_with_the_declared_ranges(make_run):
    run = make_run(LogSpec(n_steps=6))
    featurize(run, ALL)
    path = run / "features" / "demo_0000.parquet"
    declared = {c: list(r) for p in all_programs() for c, r in p.columns().items()}
    meta = pq.read_metadata(path).metadata
    assert json.loads(meta[C.RANGES_METADATA_KEY.encode()]) == declared
    arrow = pq.read_table(path)
    assert arrow.num_rows == 6
    assert str(arrow.schema.field("s.blob.door.x").type) == "double"
    assert str(arrow.schema.field("step").type) == "int64"
    assert str(arrow.schema.field("segment_index").type) == "int32"
    con = duckdb.connect()
    (ranges,) = con.execute("SELECT value FROM parquet_kv_metadata(?) WHERE key = ?",
                            [str(path), C.RANGES_METADATA_KEY.encode()]).fetchone()
    assert json.loads(ranges) == declared
    n, nulls = con.execute(f"SELECT count(*), count(*) - count(\"s.blob.wrist.x\") "
                           f"FROM read_parquet('{path}')").fetchone()
    assert (n, nulls) == (6, 0)


def test_only_the_programs_the_library_needs_are_run(make_run, tmp_path):
    lib = tmp_path / "lib.toml"
    lib.write_text('[[abstraction]]\nname = "D"\nsensors = ["s.blob.door.x", "s.sonar_hole.*"]\n'
                   'motor = "navigation"\n')
    run = make_run(LogSpec(n_steps=4))
    featurize(run, FeaturizeConfig(abstractions=lib))
    cols = table(run).columns
    assert [c for c in cols if c.startswith(("s.", "m.", "a."))] == (
        [f"s.blob.door.{f}" for f in "hwxy"]
        + [f"s.sonar_hole.{f}" for f in ("angle_center", "angle_left", "angle_right",
                                         "dist_center")]
        + ["m.navigation.speed", "m.navigation.turn", "a.navigation.speed",
           "a.navigation.turn"])


def test_default_library_needs_every_program(make_run):
    run = make_run(LogSpec(n_steps=2))
    featurize(run)
    assert len(table(run).columns) == len(C.KEY_COLUMNS) + 63


def test_complete_tables_are_skipped_and_stale_ones_redone(make_run):
    run = make_run(LogSpec(n_steps=4, demo_id="a"), LogSpec(n_steps=4, demo_id="b"))
    assert featurize(run, ALL).written == 2
    again = featurize(run, ALL)
    assert (again.written, again.up_to_date) == (0, 2)
    # A re-recorded log (newer, different length) makes its table stale.
    write_log(run / "logs" / "b.mcap", LogSpec(n_steps=6, demo_id="b"))
    later = os.stat(run / "features" / "b.parquet").st_mtime_ns + 1_000_000
    os.utime(run / "logs" / "b.mcap", ns=(later, later))
    third = featurize(run, ALL)
    assert (third.written, third.up_to_date) == (1, 1)
    assert table(run, "b").height == 6
    # The default library needs every program: same columns, nothing to redo.
    assert featurize(run).up_to_date == 2
    # A library that needs other columns redoes every table.
    lib = run / "lib.toml"
    lib.write_text('[[abstraction]]\nname = "A"\nsensors = ["s.arm.*"]\nmotor = "arm"\n')
    assert featurize(run, FeaturizeConfig(abstractions=lib)).written == 2
    assert not list((run / "features").glob(".tmp-*"))


def test_another_topic_map_needs_no_code_change(make_run, tmp_path):
    # Read the right camera (written mirrored) instead: x becomes 1 - x.
    cfg_file = tmp_path / "featurize.toml"
    cfg_file.write_text('[featurize]\nall_programs = true\n[featurize.topics]\n'
                        f'camera = "{SC.TOPIC_CAMERA_RIGHT_IMAGE}"\n')
    run = make_run(LogSpec(n_steps=2))
    featurize(run, FeaturizeConfig.load([str(cfg_file)]))
    x, _, w, _ = synthlog.door_rect(0)
    assert table(run)["s.blob.door.x"][0] == pytest.approx(1 - (x + w / 2) / synthlog.W)


def test_online_step_api_gives_the_offline_table(tmp_path):
    path = write_log(tmp_path / "mem.mcap", LogSpec(n_steps=10))
    topics = FeaturizeConfig().topics
    offline = featurize_stream(path, StepFeaturizer(all_programs(), topics))
    # Online: a fresh featurizer fed message by message (decoded by mcap-ros2-support, not the
    # logs' decoder), features read after each step's messages (steps are delimited by log
    # time, as a controller loop would see them), then the step closed (its commands become
    # the levels in force).
    buf = io.BytesIO(path.read_bytes())
    online = StepFeaturizer(all_programs(), topics)
    rows, current = [], None
    for _, channel, message, decoded in make_reader(buf).iter_decoded_messages():
        if current is not None and message.log_time != current:
            rows.append(online.features())
            online.end_step()
        current = message.log_time
        online.update(channel.topic, decoded)
    rows.append(online.features())
    assert len(rows) == 10
    for step, row in enumerate(rows):    # online, against the log's closed forms
        check_row(step, row)
    for c in offline.feature_columns:    # and every column exactly as the offline table
        assert offline.columns[c] == [r[c] for r in rows], c


def test_a_log_written_out_of_time_order_gives_the_same_table(tmp_path):
    tables = []
    for reversed_order in (False, True):
        path = write_log(tmp_path / str(reversed_order) / "demo.mcap",
                         LogSpec(n_steps=8, reversed_order=reversed_order))
        result = featurize_stream(path, StepFeaturizer(all_programs(), FeaturizeConfig().topics))
        tables.append(result.columns)
    assert tables[0] == tables[1]
    assert tables[1]["step"] == list(range(8))

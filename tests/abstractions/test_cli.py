"""`sas-pipe featurize` on bad input: one clear line, other logs still done, no partial table."""

import json

import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.artifacts.feature_table import PROVENANCE_METADATA_KEY
from sas_pipe.cli import main
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec


def invoke(*args):
    result = CliRunner().invoke(main, ["featurize", *map(str, args)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exc_info
    return result


def error_lines(result):
    return [line for line in result.stderr.splitlines()
            if line.strip() and not line.startswith("warning:")]


def features(run):
    return sorted(p.name for p in (run / "features").iterdir())


def test_good_run_prints_one_summary_line(make_run):
    run = make_run(LogSpec(n_steps=4, demo_id="a"), LogSpec(n_steps=4, demo_id="b"))
    result = invoke(run, "--workers", "1")
    assert result.exit_code == 0, result.output
    assert result.stdout.strip().splitlines() == [
        f"featurize: 2 table(s) written, 0 up to date, 0 failed, 8 steps -> {run / 'features'}"]
    assert features(run) == ["a.parquet", "b.parquet"]


def truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def corrupt(path):
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = b"\xff" * 64
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage,needle", [(truncate, "truncated or corrupt"),
                                           (corrupt, "truncated or corrupt")])
def test_damaged_log_is_named_and_the_others_still_processed(make_run, damage, needle):
    run = make_run(LogSpec(n_steps=4, demo_id="bad"), LogSpec(n_steps=4, demo_id="good"))
    damage(run / "logs" / "bad.mcap")
    result = invoke(run)
    assert result.exit_code == 4   # the batch policy: one log failed, the other is written
    (line,) = error_lines(result)
    assert line.startswith("error: ") and "bad.mcap: " in line
    assert needle in line and "Traceback" not in result.output
    assert features(run) == ["good.parquet"]
    assert "1 table(s) written, 0 up to date, 1 failed" in result.stdout


def warning_lines(result):
    return [line for line in result.stderr.splitlines() if line.startswith("warning:")]


def test_a_missing_channel_leaves_its_programs_out(make_run):
    """The log has its clock: the programs that read the missing topic are left out of its
    table, in one warning naming them and the abstractions that need them; the rest computed."""
    run = make_run(LogSpec(n_steps=4, omit=(SC.TOPIC_SONAR,)))
    result = invoke(run)
    assert result.exit_code == 0, result.output
    assert error_lines(result) == []
    (line,) = warning_lines(result)
    assert line.startswith("warning: 1 table(s) (demo_0000) lack the inputs of 2 program(s), "
                           "left out: sonar_hole, sonar_object (sonar: no channel "
                           f"{SC.TOPIC_SONAR}); the abstractions that need them")
    assert "SonarObject, SonarHole, SonarHoleDoorBlob" in line
    assert features(run) == ["demo_0000.parquet"]
    table = pl.read_parquet(run / C.FEATURES_DIR / "demo_0000.parquet")
    assert not [c for c in table.columns if "sonar" in c] and "s.arm.q0" in table.columns
    prov = json.loads(pl.read_parquet_metadata(run / C.FEATURES_DIR / "demo_0000.parquet")[
        PROVENANCE_METADATA_KEY])
    assert set(prov["left_out"]) == {"sonar_hole", "sonar_object"}
    again = invoke(run)   # up to date, and still said
    assert "1 up to date" in again.stdout and warning_lines(again) == [line]


def test_a_log_that_feeds_no_program_fails_naming_every_input(make_run):
    run = make_run(LogSpec(n_steps=4, omit=(SC.TOPIC_SONAR,)))
    result = invoke(run, "--abstractions", _library(run, "SonarObject", "sonar_object",
                                                    "navigation"),
                    "--topic", "cmd_vel=/nothing/here")
    assert result.exit_code == 4
    (line,) = error_lines(result)
    assert "2 input(s) missing: sonar needs sensor_msgs/msg/LaserScan (no channel " in line
    assert "cmd_vel needs geometry_msgs/msg/Twist (no channel /nothing/here" in line
    assert features(run) == []


def _library(run, name, sensor, motor):
    path = run / "lib.toml"
    path.write_text(f'[[abstraction]]\nname = "{name}"\nsensors = ["s.{sensor}.*"]\n'
                    f'motor = "{motor}"\n')
    return path


def test_channel_with_an_unexpected_schema_is_named(make_run):
    run = make_run(LogSpec(n_steps=4, schema_override={SC.TOPIC_CMD_VEL: "sas_pipe_msgs/msg/Segment"}))
    result = invoke(run)
    assert result.exit_code == 4
    (line,) = error_lines(result)
    assert (f"cmd_vel needs geometry_msgs/msg/Twist ({SC.TOPIC_CMD_VEL} is a "
            "sas_pipe_msgs/msg/Segment; the log has no geometry_msgs/msg/Twist channel)") in line
    assert features(run) == []


def _foreign(run, **changes):
    """The run's one log rewritten by the mcap library (tests/logs/mcap_variants.py) with
    `changes` (rename=, profile=, encodings=), in place."""
    from tests.logs.mcap_variants import rewrite

    (log,) = (run / "logs").iterdir()
    rewrite(log, run / "x.mcap", **changes).replace(log)
    return log


RENAMED = {SC.TOPIC_SONAR: "/robot/scan", SC.TOPIC_CAMERA_LEFT_IMAGE: "/robot/camera/image",
           SC.TOPIC_CMD_VEL: "/robot/cmd_vel"}


def test_every_missing_input_is_named_with_its_type_channels_and_fix(make_run):
    """Without its clock, the log fails in one line for all of them: each role, the type it
    needs, the log's channels of that type, and the --topic options that map them; a role
    nothing can feed is said so."""
    run = make_run(LogSpec(n_steps=4, omit=(SC.TOPIC_SEGMENT,)))
    log = _foreign(run, rename=RENAMED)
    # with --clock auto (the default) the joint states are the clock: the programs of the
    # renamed topics are left out, one warning with the fixes
    auto = invoke(run)
    assert auto.exit_code == 0 and error_lines(auto) == []
    (left,) = [x for x in warning_lines(auto) if "left out" in x]
    assert ("(camera: no channel /spangle/camera/left/image/compressed; --topic "
            "camera=/robot/camera/image; cmd_vel: no channel /spangle/cmd_vel; --topic "
            "cmd_vel=/robot/cmd_vel; sonar: no channel /spangle/sonar; --topic "
            "sonar=/robot/scan)") in left
    assert features(run) == ["demo_0000.parquet"]
    (run / C.FEATURES_DIR / "demo_0000.parquet").unlink()
    result = invoke(run, "--clock", "segment")
    assert result.exit_code == 4 and "Traceback" not in result.output
    (line,) = error_lines(result)
    assert line.startswith(f"error: {log}: 4 input(s) missing: ")
    assert (f"segment needs sas_pipe_msgs/msg/Segment or std_msgs/msg/String (no channel "
            f"{SC.TOPIC_SEGMENT}; the log has no sas_pipe_msgs/msg/Segment channel)") in line
    assert (f"sonar needs sensor_msgs/msg/LaserScan (no channel {SC.TOPIC_SONAR}; the log's "
            "sensor_msgs/msg/LaserScan channels: /robot/scan)") in line
    assert (f"camera needs sensor_msgs/msg/CompressedImage (no channel "
            f"{SC.TOPIC_CAMERA_LEFT_IMAGE}; the log's sensor_msgs/msg/CompressedImage channels: "
            f"/robot/camera/image, {SC.TOPIC_CAMERA_RIGHT_IMAGE})") in line
    assert "cmd_vel needs geometry_msgs/msg/Twist" in line
    assert ("to use the log's channels: --topic sonar=/robot/scan --topic "
            "camera=/robot/camera/image --topic cmd_vel=/robot/cmd_vel") in line
    # the segment topic is the default step clock: its fix is another role as the clock
    assert "--topic cmd_vel=/robot/cmd_vel --clock joint_states" in line
    assert line.endswith("(segment is the step clock; with --clock joint_states, or another "
                         "role, the control steps are that role's messages and the segment "
                         "labels null)")
    assert features(run) == []


def test_the_topic_options_the_warning_names_feed_every_program(make_run):
    run = make_run(LogSpec(n_steps=4))
    _foreign(run, rename=RENAMED)
    (line,) = warning_lines(invoke(run))
    fix = [w.rstrip(";)") for w in line.split() if w.startswith("--topic") or "=/" in w]
    assert fix == ["--topic", "camera=/robot/camera/image", "--topic", "cmd_vel=/robot/cmd_vel",
                   "--topic", "sonar=/robot/scan"]
    result = invoke(run, *fix)
    assert result.exit_code == 0, result.output
    assert warning_lines(result) == []
    assert features(run) == ["demo_0000.parquet"]


@pytest.mark.parametrize("profile", ["protobuf", ""])
def test_an_mcap_with_another_profile_is_not_a_ros2_log(make_run, profile):
    run = make_run(LogSpec(n_steps=4))
    log = _foreign(run, profile=profile)
    result = invoke(run)
    assert result.exit_code == 4
    (line,) = error_lines(result)
    shown = f"profile {profile!r}" if profile else "no profile"
    assert line.startswith(f"error: {log}: not a ROS 2 log ({shown})")
    assert "corrupt" not in line and "record it again" not in line
    assert features(run) == []


def test_an_unsupported_serialization_is_named(make_run):
    run = make_run(LogSpec(n_steps=4))
    log = _foreign(run, encodings={SC.TOPIC_SONAR: "json"})
    result = invoke(run)
    assert result.exit_code == 4
    (line,) = error_lines(result)
    assert line.startswith(f"error: {log}: channel {SC.TOPIC_SONAR} has serialization format "
                           "'json', which sas-pipe does not decode: it reads 'cdr'")
    assert "corrupt" not in line and features(run) == []


def test_a_bag_with_an_unsupported_serialization_is_named(make_run, tmp_path):
    """As rosbag2's wrong_rmw_test bag: sqlite3 storage, serialization_format not cdr."""
    from tests.logs.bags import rewrite_as_bag

    run = make_run(LogSpec(n_steps=4))
    (log,) = (run / "logs").iterdir()
    bag = rewrite_as_bag(log, run / "logs" / "wrong_rmw", "sqlite3",
                         serialization_format="wrong_format")
    log.unlink()
    result = invoke(run)
    assert result.exit_code == 4
    (line,) = error_lines(result)
    assert line.startswith(f"error: {bag}: channels {SC.TOPIC_ARM_COMMAND}, ")
    assert "have serialization format 'wrong_format', which sas-pipe does not decode" in line
    assert "corrupt" not in line and features(run) == []


def test_image_that_does_not_decode_is_named_with_its_channel_and_time(make_run):
    run = make_run(LogSpec(n_steps=6, bad_image_step=4, demo_id="bad"),
                   LogSpec(n_steps=3, demo_id="good"))
    result = invoke(run, "--workers", "2")
    assert result.exit_code != 0
    (line,) = error_lines(result)
    assert "bad.mcap" in line and f"channel {SC.TOPIC_CAMERA_LEFT_IMAGE} at t=0.200 s" in line
    assert "does not decode" in line
    assert features(run) == ["good.parquet"]


def test_every_failure_gets_its_line(make_run):
    run = make_run(LogSpec(n_steps=2, demo_id="a", omit=(SC.TOPIC_SEGMENT, SC.TOPIC_CMD_VEL)),
                   LogSpec(n_steps=2, demo_id="b", omit=(SC.TOPIC_SEGMENT,)))
    result = invoke(run, "--clock", "segment")   # auto would take the joint states as the clock
    lines = error_lines(result)
    assert result.exit_code != 0 and len(lines) == 2
    assert "a.mcap" in lines[1] or "a.mcap" in lines[0]
    assert all(f"segment needs sas_pipe_msgs/msg/Segment or std_msgs/msg/String (no channel "
               f"{SC.TOPIC_SEGMENT}" in x for x in lines)
    assert sum("cmd_vel needs geometry_msgs/msg/Twist" in x for x in lines) == 1


def test_library_naming_a_column_that_does_not_exist(make_run, tmp_path):
    lib = tmp_path / "lib.toml"
    lib.write_text('[[abstraction]]\nname = "Knob"\nsensors = ["s.blob.knob.*"]\n'
                   'motor = "navigation"\n')
    run = make_run(LogSpec(n_steps=2))
    result = invoke(run, "--abstractions", lib)
    assert result.exit_code != 0
    (line,) = error_lines(result)
    assert str(lib) in line and "'Knob'" in line and "'s.blob.knob.*'" in line
    assert not (run / "features").exists() or features(run) == []


def test_unknown_role_in_config_and_missing_logs(make_run, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[featurize.topics]\nlidar = "/scan"\n')
    run = make_run(LogSpec(n_steps=2))
    result = invoke(run, "--config", cfg)
    assert result.exit_code != 0 and "featurize.topics" in error_lines(result)[0]
    result = invoke(tmp_path / "nowhere")
    assert result.exit_code != 0
    assert "no logs/ directory" in error_lines(result)[0]


def test_a_ros2_bag_with_no_matching_topic_gets_the_one_error(tmp_path):
    """As rosbag2's talker test bags: one std_msgs/String topic, nothing sas-pipe's programs
    read. One line: every role, the type it needs, that the bag has none, and nothing written
    (the labels are not among them: with --clock auto a bag may have none)."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    bag = tmp_path / "run" / "logs" / "talker"
    bag.parent.mkdir(parents=True)
    with Writer(bag, version=8) as writer:
        conn = writer.add_connection("/topic", "std_msgs/msg/String", typestore=store)
        String = store.types["std_msgs/msg/String"]
        for i in range(3):
            writer.write(conn, 10**9 * (i + 1),
                         store.serialize_cdr(String(data=f"Hello World: {i}"), conn.msgtype))
    result = invoke(tmp_path / "run")
    assert result.exit_code == 4 and "Traceback" not in result.output
    (line,) = error_lines(result)
    assert line.startswith(f"error: {bag}: 5 input(s) missing: joint_states needs "
                           "sensor_msgs/msg/JointState")
    for role in ("joint_states", "sonar", "camera", "cmd_vel", "arm_command"):
        assert f"{role} needs " in line
    assert line.count("the log has no ") == 5 and "segment" not in line
    assert "to use the log's channels" not in line
    assert "no other channel of this log can feed" in line
    assert features(tmp_path / "run") == []

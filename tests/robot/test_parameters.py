"""The programs' robot-specific parameters come from the abstraction library file: the packaged
one is Spangle's (it agrees with Spangle's constants), and a library file can describe another
robot's joints, limits and colours, which the programs then read, with bad tables refused in
one line naming the file."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from sas_pipe.errors import InputFileError
from sas_pipe.programs.choose import library_programs, programs_for
from sas_pipe.programs.library import load_library
from sas_pipe.programs.program import ROLE_TYPES, as_message
from sas_pipe.robot.registry import ROBOTS
from sas_pipe.robot.spangle import constants as SC

# A 7-joint arm on a fixed base pushing a red block to a green target (the Franka Panda of
# pybullet_data, as issue 33's second robot would describe it).
PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
PANDA_LIMITS = [[-2.8973, 2.8973], [-1.7628, 1.7628], [-2.8973, 2.8973], [-3.0718, -0.0698],
                [-2.8973, 2.8973], [-0.0175, 3.7525], [-2.8973, 2.8973]]
PANDA = f"""
[[abstraction]]
name = "BlockTarget"
sensors = ["s.blob_distance.block_target.*"]
motor = "arm"

[[abstraction]]
name = "ArmBlock"
sensors = ["s.arm.*", "s.blob.block.*"]
motor = "arm"

[sensors.arm]
joints = {PANDA_JOINTS}
ranges_rad = {PANDA_LIMITS}

[sensors.blob]
colours_rgb = {{ block = [0.9, 0.1, 0.1], target = [0.1, 0.8, 0.2] }}

[sensors.blob_distance]
pairs = {{ block_target = ["block", "target"] }}

[motors.arm]
joints = {PANDA_JOINTS}
variables = ["q0", "q1", "q2", "q3", "q4", "q5", "q6"]
velocity_limits_rad_s = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
gripper = "panda_finger_joint1"
gripper_opening_m = [0.0, 0.04]
""".replace("'", '"')


def write(tmp_path, text, name="lib.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def by_label(programs):
    return {p.label: p for p in programs}


def test_the_packaged_library_describes_spangle():
    progs = by_label(library_programs(load_library()))
    arm = progs["sensor arm"]
    assert arm.joints == (*SC.ARM_JOINTS, SC.WRIST_JOINT)
    assert list(arm.columns().values()) == [SC.ARM_JOINT_LIMITS_RAD[j] for j in arm.joints]
    assert progs["sensor grasped_arm"].joints == SC.ARM_JOINTS
    assert set(SC.BLOB_COLOURS_RGB) == {p.binding for p in progs.values() if p.name == "blob"}
    lib = load_library()
    assert {k: tuple(v) for k, v in lib.parameters["sensor"]["blob"]["colours_rgb"].items()} \
        == SC.BLOB_COLOURS_RGB
    for name in ("sonar_object", "sonar_hole"):
        assert progs[f"sensor {name}"].columns()[f"s.{name}.dist_center"] == (
            0.0, SC.SONAR_MAX_RANGE_M)
    nav = progs["motor navigation"].columns()
    assert nav["m.navigation.speed"] == (-SC.BASE_SPEED_LIMIT_M_S, SC.BASE_SPEED_LIMIT_M_S)
    assert nav["m.navigation.turn"] == (-SC.BASE_TURN_LIMIT_RAD_S, SC.BASE_TURN_LIMIT_RAD_S)
    arm_m = progs["motor arm"]
    assert arm_m.joints == (*SC.ARM_JOINTS, SC.WRIST_JOINT)
    assert arm_m.gripper in SC.ARM_COMMAND_NAMES
    assert arm_m.columns()["m.arm.gripper"] == SC.GRIPPER_OPENING_LIMITS_M
    assert [arm_m.columns()[c][1] for c in arm_m.level_columns()[:4]] == [
        SC.ARM_VELOCITY_LIMIT_RAD_S[j] for j in arm_m.joints]
    assert progs["motor grasped_arm"].variables == ("q0", "q1", "q2")
    # the robot's topics carry the types the programs' roles need; the LeRobot reader agrees
    from sas_pipe.logs.lerobot import ROLE_MSGTYPES

    assert ROLE_MSGTYPES == ROLE_TYPES
    spangle = ROBOTS["spangle"]
    for role, topic in spangle.topics.items():
        assert spangle.topic_types[topic] == ROLE_TYPES[role], role


def test_a_library_file_describes_another_robots_joints_and_colours(tmp_path):
    lib = load_library(write(tmp_path, PANDA))
    progs = by_label(programs_for(lib))
    # only the programs the library uses, with its parameters
    assert set(progs) == {"sensor arm", "sensor blob[block]", "sensor blob_distance[block_target]",
                          "motor arm"}
    arm = progs["sensor arm"]
    assert list(arm.columns()) == [f"s.arm.q{i}" for i in range(7)]
    assert list(arm.columns().values()) == [tuple(p) for p in PANDA_LIMITS]
    q = np.linspace(-0.3, 0.3, 7)
    arm.update("joint_states", as_message({"name": PANDA_JOINTS[::-1], "position":
                                           list(q[::-1]), "velocity": [], "effort": []}))
    assert arm.feature_values() == pytest.approx(list(q))
    # the blob colours: a red block and a green target in one image
    img = np.full((120, 160, 3), 128, np.uint8)
    cv2.rectangle(img, (10, 20), (29, 39), (26, 26, 230), -1)     # BGR of (0.9, 0.1, 0.1)
    cv2.rectangle(img, (100, 60), (109, 69), (51, 204, 26), -1)   # BGR of (0.1, 0.8, 0.2)
    frame = as_message({"format": "png", "data": cv2.imencode(".png", img)[1].tobytes()})
    block, pair = progs["sensor blob[block]"], progs["sensor blob_distance[block_target]"]
    block.update("camera", frame)
    pair.update("camera", frame)
    assert block.features() == pytest.approx({"s.blob.block.h": 20 / 120, "s.blob.block.w": 20 / 160,
                                              "s.blob.block.x": 20 / 160, "s.blob.block.y": 30 / 120})
    f = pair.features()
    assert f["s.blob_distance.block_target.dx"] == pytest.approx(105 / 160 - 20 / 160)
    assert f["s.blob_distance.block_target.dy"] == pytest.approx(65 / 120 - 30 / 120)
    motor = progs["motor arm"]
    assert motor.level_columns() == [f"m.arm.q{i}" for i in range(7)] + ["m.arm.gripper"]
    assert motor.columns()["m.arm.q4"] == (-2.61, 2.61)
    assert motor.columns()["m.arm.gripper"] == (0.0, 0.04)
    motor.update("arm_command", as_message({
        "name": [*PANDA_JOINTS, "panda_finger_joint1"], "position": [0.0] * 7 + [0.02],
        "velocity": [0.1 * i for i in range(7)] + [0.0], "effort": []}))
    assert motor.feature_values()[8:] == pytest.approx([0.1 * i for i in range(7)] + [0.02])
    # the library resolves against the columns those programs make
    cols = [c for p in progs.values() for c in p.columns()]
    assert [r.name for r in lib.resolve(cols)] == ["BlockTarget", "ArmBlock"]


def test_tables_a_library_lacks_are_the_packaged_ones(tmp_path):
    lib = load_library(write(tmp_path, PANDA))
    progs = by_label(library_programs(lib))
    assert progs["sensor grasped_arm"].joints == SC.ARM_JOINTS   # no [sensors.grasped_arm]
    assert progs["sensor sonar_object"].columns()["s.sonar_object.dist_center"][1] == 5.0
    assert not math.isclose(progs["motor arm"].columns()["m.arm.gripper"][1], 0.08)


@pytest.mark.parametrize("table,match", [
    ("[sensors.lidar]\nmax_range_m = 3.0\n", r"\[sensors\.lidar\] names no registered sensor"),
    (("[motors.arm]\njoints = ['a', 'b']\nvariables = ['q0']\nvelocity_limits_rad_s = [1.0]\n"
      "gripper = ''\n"), "velocity_limits_rad_s"),
    ("[sensors.arm]\njoints = ['a', 'b']\nranges_rad = [[0.0, 1.0]]\n", "one pair per joint"),
    ("[sensors.arm]\njoints = ['a']\nranges_rad = [[1.0, 0.0]]\n", "lo < hi"),
    ("[sensors.sonar_object]\nmax_range_m = -1\n", "max_range_m' must be a number > 0"),
    ("[sensors.blob]\ncolours_rgb = { door = [2.0, 0.0, 0.0] }\n", "colours_rgb"),
    ("[sensors.blob_distance]\npairs = { a_b = ['a', 'b'] }\n", "two blob names among"),
    ("[robot]\nname = 'x'\n", "unknown top-level key"),
])
def test_a_bad_parameter_table_is_one_line_naming_the_file(tmp_path, table, match):
    path = write(tmp_path, "[[abstraction]]\nname = 'A'\nsensors = ['s.arm.*']\nmotor = 'arm'\n"
                 + table)
    with pytest.raises(InputFileError, match=match) as info:
        programs_for(load_library(path))
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_a_table_made_with_other_parameters_is_featurized_again(recorded_logs, tmp_path):
    """The parameters can change a program's declared ranges with its columns unchanged: a
    table whose ranges are not the programs' is not up to date."""
    import json

    import polars as pl

    from sas_pipe.constants import RANGES_METADATA_KEY
    from sas_pipe.featurize import FeaturizeConfig
    from sas_pipe.featurize.stage import featurize_log, program_specs
    from sas_pipe.programs.registry import SENSORS

    log, table = recorded_logs / "demo-000000.mcap", tmp_path / "t.parquet"
    topics = dict(FeaturizeConfig().topics)

    def run(max_range_m):
        specs = program_specs([SENSORS["sonar_object"](None, {"max_range_m": max_range_m})])
        return featurize_log(log, table, topics, specs)["status"]

    assert [run(5.0), run(5.0), run(6.0), run(6.0)] == [
        "written", "up to date", "written", "up to date"]
    ranges = json.loads(pl.read_parquet_metadata(table)[RANGES_METADATA_KEY])
    assert ranges["s.sonar_object.dist_center"] == [0.0, 6.0]

"""A second robot is one registration: a toy robot (a scripted two-joint arm on a base, no
simulator: a test double of the interface's recording side) registered next to Spangle is
recorded by `record(robot=...)`, its logs name it, a run refuses logs of another robot, and its
logs featurize with its own topics and a library file describing its joints and limits."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import ClassVar

import polars as pl
import pytest

from sas_pipe.errors import RunDirError
from sas_pipe.featurize import FeaturizeConfig
from sas_pipe.featurize.stage import featurize
from sas_pipe.logs import open_log, start_time_ns
from sas_pipe.record.stage import record
from sas_pipe.robot.interface import ROBOT_KEY, DemoOutcome, Robot
from sas_pipe.robot.registry import ROBOTS
from sas_pipe.settings import StageSettings

SKILLS = ("reach", "push")
TOPICS = {"segment": "/toy/skill", "joint_states": "/toy/joint_states", "cmd_vel": "/toy/cmd_vel"}
TYPES = {"/toy/skill": "sas_pipe_msgs/msg/Segment",
         "/toy/joint_states": "sensor_msgs/msg/JointState",
         "/toy/cmd_vel": "geometry_msgs/msg/Twist"}


@dataclass(frozen=True)
class ToyConfig(StageSettings):
    SECTION = "record"
    control_rate_hz: float = 10.0
    save_segment_states: bool = False
    steps: int = 6

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), sort_keys=True)


def joints(seed: int, step: int) -> list[float]:
    return [0.1 * step + 0.01 * seed, -0.2 * step]


class Toy(Robot):
    name = "toy"
    config_class = ToyConfig
    skills = SKILLS
    topics = TOPICS
    topic_types = TYPES
    command_roles = ("cmd_vel",)
    camera_topics: ClassVar[dict[str, str]] = {}
    tracked_frames = ("base", "tip")
    models = ()
    library = "abstractions.toml"

    def record_demo(self, writer, seed, cfg, demo_id):
        writer.declare(TYPES)
        writer.start(start_time_ns(seed))
        half = cfg.steps // 2
        for step in range(cfg.steps):
            t, skill = step / cfg.control_rate_hz, int(step >= half)
            header = {"stamp": writer.stamp(t), "frame_id": ""}
            writer.write("/toy/skill", {"header": header, "index": skill, "name": SKILLS[skill],
                                        "phase": "", "phase_index": -1}, t)
            writer.write("/toy/joint_states", {"header": header, "name": ["j1", "j2"],
                                               "position": joints(seed, step), "velocity": [],
                                               "effort": []}, t)
            writer.write("/toy/cmd_vel", {"linear": {"x": 0.05 * step, "y": 0.0, "z": 0.0},
                                          "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}, t)
        writer.write_metadata({
            "demo_id": demo_id, "seed": str(seed), "config": cfg.to_json(), ROBOT_KEY: self.name,
            "success": "true", "failure": "", "steps": str(cfg.steps),
            "segments": json.dumps([["reach", 0, half - 1], ["push", half, cfg.steps - 1]])})
        return DemoOutcome(True, "", cfg.steps)

    # the closed loop's side: this double has no simulator to restore or drive
    def restore(self, *args, **kwargs):
        raise NotImplementedError("the toy robot has no simulator")

    goal = actuator = held_commands = sink = replay_command = restore


LIBRARY = """
[[abstraction]]
name = "ToyArm"
sensors = ["s.arm.*"]
motor = "navigation"

[sensors.arm]
joints = ["j1", "j2"]
ranges_rad = [[-1.0, 1.0], [-2.0, 2.0]]

[motors.navigation]
speed_limit_m_s = 0.3
turn_limit_rad_s = 0.5
"""


@pytest.fixture
def toy():
    robot = ROBOTS.register(Toy())
    try:
        yield robot
    finally:
        del ROBOTS._robots[robot.name]   # the registry has no unregister: a test's own


def test_a_registered_robot_is_recorded_and_featurized_with_its_library(toy, tmp_path):
    run = tmp_path / "run"
    summary = record(run, robot="toy", demos=2, seed=3)
    assert summary.succeeded == 2
    with open_log(run / "logs" / "demo-000003.mcap") as log:
        assert log.metadata[ROBOT_KEY] == "toy"
    manifest = json.loads((run / "manifest.json").read_text())["stages"]["record"]
    assert manifest[ROBOT_KEY] == "toy" and manifest["config"]["steps"] == 6
    lib = tmp_path / "toy.toml"
    lib.write_text(LIBRARY)
    featurize(run, FeaturizeConfig(topics=TOPICS, abstractions=lib))
    table = pl.read_parquet(run / "features" / "demo-000004.parquet")
    assert table["segment"].to_list() == ["reach"] * 3 + ["push"] * 3
    assert table["s.arm.q0"].to_list() == pytest.approx([joints(4, s)[0] for s in range(6)])
    assert table["s.arm.q1"].to_list() == pytest.approx([joints(4, s)[1] for s in range(6)])
    ranges = json.loads(pl.read_parquet_metadata(run / "features" / "demo-000004.parquet")[
        "sas_pipe.ranges"])
    assert ranges["s.arm.q1"] == [-2.0, 2.0] and ranges["m.navigation.speed"] == [-0.3, 0.3]


def test_a_run_holds_one_robots_logs(toy, tmp_path):
    run = tmp_path / "run"
    record(run, robot="toy", demos=1, seed=0)
    with pytest.raises(RunDirError, match="robot 'toy', not 'spangle'"):
        record(run, demos=1, seed=0)

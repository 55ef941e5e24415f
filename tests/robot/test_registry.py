"""The robot registry: Spangle registered by name, lookups that miss name the registered
robots, a log's robot found from its metadata (none: Spangle), `record --robot`."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from sas_pipe.cli import main
from sas_pipe.errors import UnknownNameError
from sas_pipe.robot.interface import ROBOT_KEY, Robot
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS, RobotRegistry, robot_of


def test_spangle_is_registered_and_describes_its_task():
    spangle = ROBOTS["spangle"]
    assert isinstance(spangle, Robot) and DEFAULT_ROBOT == "spangle"
    assert spangle.skills[0] == "approach" and len(spangle.skills) == len(set(spangle.skills))
    assert spangle.skill_index(spangle.skills[-1]) == len(spangle.skills) - 1
    # every topic it names has a logged type, and the command roles are among its topics
    assert set(spangle.topics.values()) <= set(spangle.topic_types)
    assert set(spangle.camera_topics.values()) <= set(spangle.topic_types)
    assert all(role in spangle.topics for role in spangle.command_roles)
    assert type(spangle.config()) is spangle.config_class
    with pytest.raises(ValueError, match="no skill 'fly'"):
        spangle.skill_index("fly")


def test_a_duplicate_name_is_refused_and_a_miss_lists_the_names():
    reg = RobotRegistry()
    reg.register(ROBOTS["spangle"])
    with pytest.raises(ValueError, match="already registered"):
        reg.register(ROBOTS["spangle"])
    with pytest.raises(TypeError):
        reg.register(object())
    with pytest.raises(UnknownNameError, match="unknown robot 'panda'; known: spangle"):
        reg["panda"]


def test_a_log_without_a_robot_name_is_the_default_robots():
    assert robot_of({}) is ROBOTS[DEFAULT_ROBOT]
    assert robot_of(None) is ROBOTS[DEFAULT_ROBOT]
    assert robot_of({ROBOT_KEY: "spangle"}) is ROBOTS["spangle"]
    with pytest.raises(UnknownNameError, match="known: panda, spangle"):
        robot_of({ROBOT_KEY: "kuka"})


def test_record_an_unknown_robot_is_one_line_and_writes_nothing(tmp_path):
    run = tmp_path / "run"
    result = CliRunner().invoke(main, ["record", str(run), "--demos", "1", "--robot", "kuka"])
    assert result.exit_code != 0
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "unknown robot 'kuka'; known: panda, spangle" in lines[0], lines
    assert not (run / "logs").exists()


def test_recorded_logs_and_the_manifest_name_the_robot(recorded_logs):
    from sas_pipe.logs import open_log

    with open_log(recorded_logs / "demo-000000.mcap") as log:
        assert log.metadata[ROBOT_KEY] == "spangle"
    manifest = json.loads((recorded_logs.parent / "manifest.json").read_text())
    assert manifest["stages"]["record"][ROBOT_KEY] == "spangle"

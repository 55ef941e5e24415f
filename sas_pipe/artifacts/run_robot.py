"""The robot a run was recorded with, and the defaults it gives the stages that read its logs:
its topics (featurize) and its packaged abstraction library (featurize, select, segment), so
that `sas-pipe featurize RUN` and `sas-pipe select RUN` work on a run of any registered robot
as they do on the default robot's. A run whose record manifest names no robot (recorded before
the name was kept, or logs from elsewhere) is the default robot's, and nothing changes."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TypeVar

from sas_pipe.data_files import data_path
from sas_pipe.fsutil import stage_entry
from sas_pipe.robot.interface import ROBOT_KEY, Robot
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS

C = TypeVar("C")


def recorded_robot(run_dir: str | os.PathLike[str]) -> Robot:
    """The robot of RUN's record manifest (the default robot where it names none)."""
    return ROBOTS[stage_entry(Path(run_dir), "record").get(ROBOT_KEY) or DEFAULT_ROBOT]


def with_robot_library(cfg: C, run_dir: str | os.PathLike[str]) -> C:
    """`cfg` (a stage config with an `abstractions` field) with the run's robot's packaged
    library where none was given and the robot is not the default one (whose library is the
    packaged default already: its configs stay as they were, byte for byte)."""
    robot = recorded_robot(run_dir)
    if cfg.abstractions is not None or robot.name == DEFAULT_ROBOT:
        return cfg
    return dataclasses.replace(cfg, abstractions=data_path(robot.library))


def robot_topics(topics: Mapping[str, str], defaults: Mapping[str, str], robot: Robot
                 ) -> dict[str, str]:
    """`topics` (every role, the default robot's where the user gave none) with each role still
    at the default robot's topic taken from `robot`'s topics, where it has that role."""
    return {role: (robot.topics.get(role, topic) if topic == defaults.get(role) else topic)
            for role, topic in topics.items()}

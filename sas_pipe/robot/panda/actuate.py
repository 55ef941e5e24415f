"""A policy's output -> the `arm` motor program's command levels -> the Panda's joint
velocity commands.

The levels are the driven joints' velocity commands (m.arm.*, within their limit): with
increments (select's default) m + a, with absolute actions the levels themselves, clipped to
the limits (the m columns' declared ranges, from the library's [motors.arm] table). The
joints not driven hold the home pose and the fingers stay shut, as in the demonstrations.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sas_pipe.errors import SasPipeError
from sas_pipe.programs.registry import MOTORS
from sas_pipe.robot.interface import policy_outputs
from sas_pipe.robot.panda import constants as K
from sas_pipe.robot.panda.demonstrator import Command


class Actuator:
    """Drives the Panda with motor program `motor`'s levels (only `arm`: its variables are
    the driven joints, in DRIVEN_JOINTS' order); `parameters`: the robot's library's program
    tables (`Robot.parameters()`)."""

    def __init__(self, motor: str, action_columns: Sequence[str] | None,
                 parameters: Mapping[str, Mapping[str, Mapping[str, Any]]]):
        if motor != "arm":
            raise SasPipeError(f"the panda cannot be driven by motor program {motor!r} (it is "
                               "driven by arm)")
        table = parameters.get("motor", {}).get(motor, {})
        prog = MOTORS.build(motor, parameters)
        if tuple(table.get("joints", ())) != K.DRIVEN_JOINTS:
            raise SasPipeError(f"the library's [motors.{motor}] joints must be "
                               f"{', '.join(K.DRIVEN_JOINTS)}")
        levels = prog.level_columns()
        self.increments, actions = policy_outputs(motor, levels, prog.action_columns(),
                                                  action_columns)
        self.level_columns, self.action_columns = levels, actions
        ranges = prog.columns()
        self.lo = np.array([ranges[c][0] for c in levels])
        self.hi = np.array([ranges[c][1] for c in levels])

    def next_levels(self, levels: np.ndarray, u: np.ndarray) -> np.ndarray:
        """m + a (increments) or u (levels), clipped to the limits; a NaN output changes
        nothing (or is a level of 0)."""
        du = np.nan_to_num(np.asarray(u, float), nan=0.0)
        return np.clip(np.asarray(levels, float) + du if self.increments else du,
                       self.lo, self.hi)

    def drive(self, levels: np.ndarray, ep) -> Command:
        qd = np.clip(np.asarray(levels, float), self.lo, self.hi)
        return Command(ep.skill, "", qd)

    def held(self, command: Command) -> Mapping[str, float]:
        return {}

    def logged(self, skill: int, command: Command) -> Command:
        return Command(skill, "", command.qd.copy())

"""Motor program `arm`: the velocity commands of the 3 arm joints, the wrist and the gripper."""

from __future__ import annotations

from typing import Any

from sas_pipe.abstractions.joints import named_values
from sas_pipe.abstractions.program import ROLE_ARM_COMMAND, Features, Program, Range
from sas_pipe.abstractions.registry import MOTORS
from sas_pipe.constants import (
    ARM_COMMAND_NAMES,
    ARM_JOINTS,
    ARM_VELOCITY_LIMIT_RAD_S,
    GRIPPER_VELOCITY_LIMIT_M_S,
    WRIST_JOINT,
)


@MOTORS.register
class ArmMotor(Program):
    """m.arm.{q0,q1,q2} (rad/s), m.arm.wrist (rad/s), m.arm.gripper (opening rate, m/s).

    Read from the `velocity` field of /spangle/arm/command (what the PID actually sent); ranges
    are the command limits, symmetric about zero.
    """

    name = "arm"
    kind = "motor"
    roles = (ROLE_ARM_COMMAND,)
    variables: tuple[str, ...] = ("q0", "q1", "q2", "wrist", "gripper")
    commands: tuple[str, ...] = ARM_COMMAND_NAMES

    def _ranges(self) -> dict[str, Range]:
        limits = [ARM_VELOCITY_LIMIT_RAD_S[j] for j in ARM_JOINTS]
        limits += [ARM_VELOCITY_LIMIT_RAD_S[WRIST_JOINT], GRIPPER_VELOCITY_LIMIT_M_S]
        return {v: (-lim, lim) for v, lim in zip(self.variables, limits)}

    def reset(self) -> None:
        self._u: list[float] | None = None

    def update(self, role: str, msg: Any) -> None:
        if role == ROLE_ARM_COMMAND:
            self._u = named_values(msg, "velocity", self.commands, self.label, role)

    def features(self) -> Features:
        if self._u is None:
            return self._named(None)
        return self._named(dict(zip(self.variables, self._u)))

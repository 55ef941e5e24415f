"""Motor program `arm`: the velocity commands of the 3 arm joints and the wrist, and the
gripper's opening set-point."""

from __future__ import annotations

from typing import Any

from sas_pipe.constants import (
    ARM_JOINTS,
    ARM_VELOCITY_LIMIT_RAD_S,
    GRIPPER_OPENING_LIMITS_M,
    WRIST_JOINT,
)
from sas_pipe.programs.joints import named_values
from sas_pipe.programs.motors.base import MotorProgram
from sas_pipe.programs.program import ROLE_ARM_COMMAND, Range
from sas_pipe.programs.registry import MOTORS

GRIPPER = "gripper"  # the gripper's entry in /spangle/arm/command (constants.ARM_COMMAND_NAMES)


@MOTORS.register
class ArmMotor(MotorProgram):
    """m.arm.{q0,q1,q2,wrist} (rad/s): the joint velocity commands in force, from the
    `velocity` field of /spangle/arm/command (what the PID sent the motors); m.arm.gripper (m):
    the gripper's opening set-point in force, from the `position` field's gripper entry (the
    gripper is commanded by its opening; its servo, constants.GRIPPER_SERVO_GAIN_PER_S, makes
    the rate). a.arm.*: their change this step (motors/base.py)."""

    name = "arm"
    roles = (ROLE_ARM_COMMAND,)
    variables: tuple[str, ...] = ("q0", "q1", "q2", "wrist", "gripper")
    joints: tuple[str, ...] = (*ARM_JOINTS, WRIST_JOINT)   # velocity-commanded, in order
    gripper = True                                         # last variable: the set-point

    def _level_ranges(self) -> dict[str, Range]:
        out = {v: (-ARM_VELOCITY_LIMIT_RAD_S[j], ARM_VELOCITY_LIMIT_RAD_S[j])
               for v, j in zip(self.variables, self.joints)}
        if self.gripper:
            out[self.variables[-1]] = GRIPPER_OPENING_LIMITS_M
        return out

    def _levels(self, role: str, msg: Any) -> list[float]:
        values = named_values(msg, "velocity", self.joints, self.label, role)
        if self.gripper:
            values += named_values(msg, "position", (GRIPPER,), self.label, role)
        return values

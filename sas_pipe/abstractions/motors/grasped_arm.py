"""Motor program `grasped_arm`: the three arm joints' velocity commands (wrist and gripper hold)."""

from __future__ import annotations

from sas_pipe.abstractions.motors.arm import ArmMotor
from sas_pipe.abstractions.program import Range
from sas_pipe.abstractions.registry import MOTORS
from sas_pipe.constants import ARM_JOINTS, ARM_VELOCITY_LIMIT_RAD_S


@MOTORS.register
class GraspedArmMotor(ArmMotor):
    """m.grasped_arm.{q0,q1,q2} (rad/s), from /spangle/arm/command's velocity field."""

    name = "grasped_arm"
    variables = ("q0", "q1", "q2")
    commands = ARM_JOINTS

    def _ranges(self) -> dict[str, Range]:
        return {v: (-ARM_VELOCITY_LIMIT_RAD_S[j], ARM_VELOCITY_LIMIT_RAD_S[j])
                for v, j in zip(self.variables, self.commands)}

"""Motor program `grasped_arm`: the three arm joints' velocity commands (wrist and gripper hold)."""

from __future__ import annotations

from sas_pipe.constants import ARM_JOINTS
from sas_pipe.programs.motors.arm import ArmMotor
from sas_pipe.programs.registry import MOTORS


@MOTORS.register
class GraspedArmMotor(ArmMotor):
    """m.grasped_arm.{q0,q1,q2} (rad/s): the velocity commands in force, from
    /spangle/arm/command's velocity field; a.grasped_arm.*: their change this step."""

    name = "grasped_arm"
    variables = ("q0", "q1", "q2")
    joints = ARM_JOINTS
    gripper = False

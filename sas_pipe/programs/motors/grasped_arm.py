"""Motor program `grasped_arm`: the arm joints' velocity commands while the wrist and the
gripper hold the grasp (Spangle's: the three arm joints, no gripper)."""

from __future__ import annotations

from sas_pipe.programs.motors.arm import ArmMotor
from sas_pipe.programs.registry import MOTORS


@MOTORS.register
class GraspedArmMotor(ArmMotor):
    """m.grasped_arm.<variable> (rad/s): as `arm`, over its own `joints` (and no gripper unless
    its parameters name one); a.grasped_arm.*: their change this step."""

    name = "grasped_arm"

"""Sensor program `grasped_arm`: the three arm joint positions (the wrist holds the grasp)."""

from __future__ import annotations

from sas_pipe.constants import ARM_JOINTS
from sas_pipe.programs.registry import SENSORS
from sas_pipe.programs.sensors.arm import ArmSensor


@SENSORS.register
class GraspedArmSensor(ArmSensor):
    """s.grasped_arm.{q0,q1,q2} (rad): as `arm` without the wrist."""

    name = "grasped_arm"
    joints = ARM_JOINTS

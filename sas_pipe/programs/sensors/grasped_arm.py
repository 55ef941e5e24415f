"""Sensor program `grasped_arm`: the arm joint positions while the wrist holds the grasp
(Spangle's: the three arm joints; the `joints` parameter)."""

from __future__ import annotations

from sas_pipe.programs.registry import SENSORS
from sas_pipe.programs.sensors.arm import ArmSensor


@SENSORS.register
class GraspedArmSensor(ArmSensor):
    """s.grasped_arm.{q0,q1,...} (rad): as `arm`, over its own `joints`."""

    name = "grasped_arm"

"""Motor program `navigation`: the base's forward speed and rate of turn (geometry_msgs/Twist)."""

from __future__ import annotations

from typing import Any

from sas_pipe.constants import BASE_SPEED_LIMIT_M_S, BASE_TURN_LIMIT_RAD_S
from sas_pipe.programs.motors.base import MotorProgram
from sas_pipe.programs.program import ROLE_CMD_VEL, Range
from sas_pipe.programs.registry import MOTORS


@MOTORS.register
class NavigationMotor(MotorProgram):
    """m.navigation.speed (m/s) = linear.x, m.navigation.turn (rad/s, CCW) = angular.z in
    force; a.navigation.{speed,turn}: their change this step (motors/base.py)."""

    name = "navigation"
    roles = (ROLE_CMD_VEL,)
    variables = ("speed", "turn")

    def _level_ranges(self) -> dict[str, Range]:
        return {"speed": (-BASE_SPEED_LIMIT_M_S, BASE_SPEED_LIMIT_M_S),
                "turn": (-BASE_TURN_LIMIT_RAD_S, BASE_TURN_LIMIT_RAD_S)}

    def _levels(self, role: str, msg: Any) -> list[float]:
        return [float(msg.linear.x), float(msg.angular.z)]

"""Motor program `navigation`: the base's forward speed and rate of turn (geometry_msgs/Twist)."""

from __future__ import annotations

from typing import Any

from sas_pipe.programs.motors.base import HOLD_ZERO, MotorProgram
from sas_pipe.programs.params import positive
from sas_pipe.programs.program import ROLE_CMD_VEL, Range
from sas_pipe.programs.registry import MOTORS


@MOTORS.register
class NavigationMotor(MotorProgram):
    """m.navigation.speed (m/s) = linear.x, m.navigation.turn (rad/s, CCW) = angular.z in
    force, within the `speed_limit_m_s` and `turn_limit_rad_s` parameters (the base's command
    limits); a.navigation.{speed,turn}: their change this step (motors/base.py)."""

    name = "navigation"
    roles = (ROLE_CMD_VEL,)
    variables = ("speed", "turn")

    def configure(self) -> None:
        self.speed_limit = positive(self.kind, self.name, "speed_limit_m_s",
                                    self.param("speed_limit_m_s"))
        self.turn_limit = positive(self.kind, self.name, "turn_limit_rad_s",
                                   self.param("turn_limit_rad_s"))

    def _level_ranges(self) -> dict[str, Range]:
        return {"speed": (-self.speed_limit, self.speed_limit),
                "turn": (-self.turn_limit, self.turn_limit)}

    def _levels(self, role: str, msg: Any) -> list[float]:
        return [float(msg.linear.x), float(msg.angular.z)]

    def channels(self) -> dict[str, tuple[str, str]]:
        return {self.prefix + "speed": (f"{ROLE_CMD_VEL}.linear.x", HOLD_ZERO),
                self.prefix + "turn": (f"{ROLE_CMD_VEL}.angular.z", HOLD_ZERO)}

"""Motor program `navigation`: the base's forward speed and rate of turn (geometry_msgs/Twist)."""

from __future__ import annotations

from typing import Any

from sas_pipe.abstractions.program import ROLE_CMD_VEL, Features, Program, Range
from sas_pipe.abstractions.registry import MOTORS
from sas_pipe.constants import BASE_SPEED_LIMIT_M_S, BASE_TURN_LIMIT_RAD_S


@MOTORS.register
class NavigationMotor(Program):
    """m.navigation.speed (m/s) = linear.x, m.navigation.turn (rad/s, CCW) = angular.z."""

    name = "navigation"
    kind = "motor"
    roles = (ROLE_CMD_VEL,)

    def _ranges(self) -> dict[str, Range]:
        return {"speed": (-BASE_SPEED_LIMIT_M_S, BASE_SPEED_LIMIT_M_S),
                "turn": (-BASE_TURN_LIMIT_RAD_S, BASE_TURN_LIMIT_RAD_S)}

    def reset(self) -> None:
        self._u: tuple[float, float] | None = None

    def update(self, role: str, msg: Any) -> None:
        if role == ROLE_CMD_VEL:
            self._u = (float(msg.linear.x), float(msg.angular.z))

    def features(self) -> Features:
        if self._u is None:
            return self._named(None)
        return self._named({"speed": self._u[0], "turn": self._u[1]})

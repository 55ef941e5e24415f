"""Sensor program `arm`: the arm's joint positions, q0..q2 the arm joints and q3 the wrist roll."""

from __future__ import annotations

from typing import Any

from sas_pipe.constants import ARM_JOINT_LIMITS_RAD, ARM_JOINTS, WRIST_JOINT
from sas_pipe.programs.joints import named_values
from sas_pipe.programs.program import ROLE_JOINT_STATES, Program, Range
from sas_pipe.programs.registry import SENSORS


@SENSORS.register
class ArmSensor(Program):
    """s.arm.{q0,q1,q2,q3} (rad), from the joint_states positions, ranges the joint limits."""

    name = "arm"
    kind = "sensor"
    roles = (ROLE_JOINT_STATES,)
    joints: tuple[str, ...] = ARM_JOINTS + (WRIST_JOINT,)

    def _ranges(self) -> dict[str, Range]:
        return {f"q{i}": ARM_JOINT_LIMITS_RAD[j] for i, j in enumerate(self.joints)}

    def reset(self) -> None:
        self._q: list[float] | None = None

    def update(self, role: str, msg: Any) -> None:
        if role == ROLE_JOINT_STATES:
            self._q = named_values(msg, "position", self.joints, self.label, role)

    def feature_values(self) -> list[float | None]:
        return [None] * len(self.joints) if self._q is None else list(self._q)

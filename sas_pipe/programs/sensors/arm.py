"""Sensor program `arm`: the arm's joint positions, q<i> the i-th of its `joints` parameter
(Spangle's: the three arm joints and the wrist roll)."""

from __future__ import annotations

from typing import Any

from sas_pipe.programs.joints import named_values
from sas_pipe.programs.params import ProgramParameterError, names, number_pairs
from sas_pipe.programs.program import ROLE_JOINT_STATES, Program, Range
from sas_pipe.programs.registry import SENSORS


@SENSORS.register
class ArmSensor(Program):
    """s.arm.{q0,q1,...} (rad), from the joint_states positions of the `joints` parameter;
    ranges the `ranges_rad` parameter (the joint limits)."""

    name = "arm"
    kind = "sensor"
    roles = (ROLE_JOINT_STATES,)

    def configure(self) -> None:
        self.joints = names(self.kind, self.name, "joints", self.param("joints"))
        self.limits = number_pairs(self.kind, self.name, "ranges_rad", self.param("ranges_rad"))
        if len(self.limits) != len(self.joints):
            raise ProgramParameterError(self.kind, self.name, "ranges_rad",
                                        f"must have one pair per joint ({len(self.joints)})")

    def _ranges(self) -> dict[str, Range]:
        return {f"q{i}": lim for i, lim in enumerate(self.limits)}

    def reset(self) -> None:
        self._q: list[float] | None = None

    def update(self, role: str, msg: Any) -> None:
        if role == ROLE_JOINT_STATES:
            self._q = named_values(msg, "position", self.joints, self.label, role)

    def feature_values(self) -> list[float | None]:
        return [None] * len(self.joints) if self._q is None else list(self._q)

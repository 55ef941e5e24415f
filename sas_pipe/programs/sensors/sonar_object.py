"""Sensor program `sonar_object`: the nearest object on the sonar ring (rule: sonar_ring.py)."""

from __future__ import annotations

import math
from typing import Any

from sas_pipe.programs.params import positive
from sas_pipe.programs.program import ROLE_SONAR, Program, Range
from sas_pipe.programs.registry import SENSORS
from sas_pipe.programs.sonar_ring import (
    DEFAULT_JUMP_M,
    DEFAULT_MAX_HOLE_WIDTH_M,
    RING_CACHE,
    Ring,
    RingFeature,
)


@SENSORS.register
class SonarObject(Program):
    """s.sonar_object.{angle_center,angle_left,angle_right} (rad, CCW from forward, [-pi, pi]),
    s.sonar_object.dist_center (m, [0, the `max_range_m` parameter]); all null when nothing
    echoes. The ring's count and bearings are each scan's own."""

    name = "sonar_object"
    kind = "sensor"
    roles = (ROLE_SONAR,)
    jump_m = DEFAULT_JUMP_M
    max_hole_width_m = DEFAULT_MAX_HOLE_WIDTH_M

    def configure(self) -> None:
        self.max_range_m = positive(self.kind, self.name, "max_range_m",
                                    self.param("max_range_m"))

    def _ranges(self) -> dict[str, Range]:
        return {"angle_center": (-math.pi, math.pi), "angle_left": (-math.pi, math.pi),
                "angle_right": (-math.pi, math.pi), "dist_center": (0.0, self.max_range_m)}

    def reset(self) -> None:
        self._value: RingFeature | None = None

    def update(self, role: str, msg: Any) -> None:
        if role == ROLE_SONAR:
            ring = RING_CACHE.get(msg, self.jump_m, self.max_hole_width_m)
            self._value = self._pick(ring)

    def _pick(self, ring: Ring) -> RingFeature | None:
        return ring.nearest_object()

    def feature_values(self) -> list[float | None]:
        v = self._value  # columns: angle_center, angle_left, angle_right, dist_center
        return ([None] * 4 if v is None
                else [v.angle_center, v.angle_left, v.angle_right, v.dist_center])

"""Sensor program `sonar_hole`: the nearest gap on the sonar ring, e.g. the open doorway."""

from __future__ import annotations

from sas_pipe.abstractions.registry import SENSORS
from sas_pipe.abstractions.sensors.sonar_object import SonarObject
from sas_pipe.abstractions.sonar_ring import Ring, RingFeature


@SENSORS.register
class SonarHole(SonarObject):
    """s.sonar_hole.{angle_center,angle_left,angle_right,dist_center}: the hole between two
    nearer echoes (its jambs), centre = their midpoint; null when there is no such gap."""

    name = "sonar_hole"

    def _pick(self, ring: Ring) -> RingFeature | None:
        return ring.nearest_hole()

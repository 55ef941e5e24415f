"""Sensor program `sonar_hole`: the hole the robot is heading into (e.g. the open doorway),
kept over time as the robot goes through it.

The rule (docs/featurize.md, "Sonar holes"), per scan, on the ring of sonar_ring.py:

1. **Acquire.** With no hole kept, take the holes of the scan (`Ring.holes()`: gaps between
   two jamb echoes) and keep the one the robot is heading into: the one whose centre (the
   midpoint of its jamb echo points) is nearest the base's forward axis in bearing. Its right
   and left jamb points (base frame) are kept, with their identities.
2. **Track.** On every later scan each kept jamb moves to the nearest edge of the ring (an
   echo with a depth step beside it, `Ring.edges()`) within a gate of one sonar spacing at its
   distance plus jump_m / 2 (how far a jamb's echo can move between two scans: to the
   neighbouring sonar, or by the range noise); the two jambs never take the same edge. So the
   jambs keep their identity as they swing from ahead, past the robot's sides, to behind it,
   and a jamb stays a jamb while the ring looks through the hole on either side of it. A jamb
   with no edge in its gate keeps its last point for up to MAX_COAST_SCANS scans (a missing
   echo), then the hole is dropped and step 1 runs again.
3. **Report** (`hole_geometry`): angle_right / angle_left = the bearings of the kept right and
   left jamb points; dist_center = the distance to their midpoint C; angle_center = the
   bearing of the hole's aim point A = C + n * max(0, h - t), where h is half the distance
   between the jambs, n the unit normal of the jamb line pointing through the hole (from the
   side the robot was on when the hole was acquired: the right jamb on its right) and t = n.C
   how far ahead of the base the jamb line lies. While the hole is at least h ahead, A = C;
   closer, A slides through the hole so as to stay h ahead of the base along n, so the bearing
   stays defined as the base passes between the jambs (where C itself is under the robot).
All null while no hole is kept.
"""

from __future__ import annotations

import math
from typing import Any

from sas_pipe.programs.program import ROLE_SONAR
from sas_pipe.programs.registry import SENSORS
from sas_pipe.programs.sensors.sonar_object import SonarObject
from sas_pipe.programs.sonar_ring import RING_CACHE, Ring, RingFeature, wrap

Point = tuple[float, float]
MAX_COAST_SCANS = 5   # 0.25 s at 20 Hz: a missed echo or two, not a hole that has gone


def hole_geometry(right: Point, left: Point) -> RingFeature:
    """The reported features of a hole with jamb points `right` and `left` (base frame, m):
    see the module docstring, step 3. Also used by the truth benchmark on the true jambs."""
    (xr, yr), (xl, yl) = right, left
    cx, cy = (xr + xl) / 2.0, (yr + yl) / 2.0
    ux, uy = xl - xr, yl - yr
    width = math.hypot(ux, uy)
    ax, ay = cx, cy
    if width > 1e-9:
        nx, ny = uy / width, -ux / width          # right -> left turned clockwise: through it
        t = nx * cx + ny * cy
        ahead = max(0.0, width / 2.0 - t)
        ax, ay = cx + nx * ahead, cy + ny * ahead
    return RingFeature(angle_center=wrap(math.atan2(ay, ax)),
                       angle_left=wrap(math.atan2(yl, xl)),
                       angle_right=wrap(math.atan2(yr, xr)), dist_center=math.hypot(cx, cy))


@SENSORS.register
class SonarHole(SonarObject):
    """s.sonar_hole.{angle_center,angle_left,angle_right} (rad), s.sonar_hole.dist_center (m):
    the hole the robot is heading into, tracked over scans (module docstring); null when
    there is none."""

    name = "sonar_hole"

    def reset(self) -> None:
        self._value = None
        self._jambs: list[Point] | None = None   # [right, left], base frame
        self._missed = [0, 0]

    def update(self, role: str, msg: Any) -> None:
        if role != ROLE_SONAR:
            return
        ring = RING_CACHE.get(msg, self.jump_m, self.max_hole_width_m)
        if self._jambs is not None:
            self._track(ring)
        if self._jambs is None:
            self._acquire(ring)
        self._value = None if self._jambs is None else hole_geometry(*self._jambs)

    def _acquire(self, ring: Ring) -> None:
        best, best_off = None, math.inf
        for a, b in ring.holes():
            pr, pl = ring.point(a), ring.point(b)
            off = abs(math.atan2((pr[1] + pl[1]) / 2.0, (pr[0] + pl[0]) / 2.0))
            if off < best_off:
                best, best_off = (pr, pl), off
        if best is not None:
            self._jambs, self._missed = list(best), [0, 0]

    def _track(self, ring: Ring) -> None:
        edges = [ring.point(i) for i in ring.edges()]
        picks: list[tuple[float, int] | None] = []
        for jamb in self._jambs:
            gate = math.hypot(*jamb) * ring.increment + ring.jump_m / 2.0
            near = [(math.dist(jamb, e), k) for k, e in enumerate(edges)]
            near = [dk for dk in near if dk[0] <= gate]
            picks.append(min(near) if near else None)
        if picks[0] is not None and picks[1] is not None and picks[0][1] == picks[1][1]:
            picks[1 if picks[1][0] > picks[0][0] else 0] = None   # the nearer jamb keeps it
        for j, pick in enumerate(picks):
            if pick is None:
                self._missed[j] += 1
            else:
                self._jambs[j], self._missed[j] = edges[pick[1]], 0
        if max(self._missed) > MAX_COAST_SCANS or math.dist(*self._jambs) > ring.max_hole_width_m:
            self._jambs = None

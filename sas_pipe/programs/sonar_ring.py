"""Segmenting the sonar ring into objects and holes (shared by `sonar_object` and `sonar_hole`).

The rule (docs/featurize.md has the pictures in words):

1. A sonar has an echo when its range is finite, >= range_min and < range_max; otherwise it
   saw nothing (no echo; the recorder writes +inf).
2. Walking round the ring, neighbouring sonars i and i+1 (mod n) belong to the same segment
   unless one has an echo and the other has not, or both have echoes more than `jump_m` apart
   (a depth discontinuity: an edge of an object). No break at all -> one segment, the ring.
3. An **object** is a segment of echoes. The nearest object is the one with the smallest
   single reading. Its right / left edge are the bearings of its first / last sonar in
   counter-clockwise order, its centre the bearing midway between them, its distance the
   reading at the centre (the mean of the two middle readings for an even count).
4. A **hole** is a gap between two echoes, its jambs: sonar a (right) and sonar b (left, less
   than half the ring counter-clockwise from a, with at least one sonar between them) such that
   the ring steps away by more than `jump_m` just inside each jamb (r[a+1] - r[a] > jump_m and
   r[b-1] - r[b] > jump_m, no echo counting as infinitely far), every sonar between them sees
   beyond the line joining the two jamb echo points by more than `jump_m` (it looks through
   the opening), and the jamb points are at most `max_hole_width_m` apart (an opening such as a
   doorway, not the open space between two walls metres apart). angle_right / angle_left are
   the jambs' bearings; the hole's centre is the midpoint of the two jamb echo points.
   `holes()` lists every such hole. Which one the `sonar_hole` program reports, and how it
   keeps it over time, is that program's rule (sensors/sonar_hole.py).
5. An **edge** is a sonar with an echo whose neighbour on at least one side has no echo or is
   farther by more than `jump_m`: a jamb stays an edge while the robot passes it (the ring
   sees through the doorway on one side of it), which is what the hole tracker follows.

Bearings are counter-clockwise from the base's forward axis, wrapped to [-pi, pi).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

DEFAULT_JUMP_M = 0.5  # larger than the recorder's sonar noise, smaller than a doorway's depth
DEFAULT_MAX_HOLE_WIDTH_M = 2.0  # wider than a doorway, narrower than the gap between two walls


@dataclass(frozen=True)
class Segment:
    """Sonars start, start+1, ..., start+length-1 (mod n), all with or all without echoes."""

    start: int
    length: int
    echo: bool


@dataclass(frozen=True)
class RingFeature:
    """angle_center, angle_left, angle_right (rad), dist_center (m)."""

    angle_center: float
    angle_left: float
    angle_right: float
    dist_center: float

    def as_dict(self) -> dict[str, float]:
        return {"angle_center": self.angle_center, "angle_left": self.angle_left,
                "angle_right": self.angle_right, "dist_center": self.dist_center}


def wrap(angle: float) -> float:
    """An angle in rad wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class Ring:
    """One scan: ranges r (m, n,), echo mask, bearing of sonar i = angle_min + i * increment.

    Plain Python over 24 numbers: faster here than numpy's per-call overhead.
    """

    def __init__(self, ranges: Sequence[float], angle_min: float, increment: float,
                 range_min: float, range_max: float, jump_m: float = DEFAULT_JUMP_M,
                 max_hole_width_m: float = DEFAULT_MAX_HOLE_WIDTH_M) -> None:
        r = list(map(float, ranges))
        self.n = len(r)
        if math.isfinite(range_min) and math.isfinite(range_max):
            # finite limits: a reading between them is finite (NaN compares False)
            self.echo = [range_min <= v < range_max for v in r]
        else:
            self.echo = [math.isfinite(v) and range_min <= v < range_max for v in r]
        self.r = [v if e else math.inf for v, e in zip(r, self.echo)]
        self.angle_min, self.increment = float(angle_min), float(increment)
        self.max_hole_width_m = float(max_hole_width_m)
        self.jump_m = float(jump_m)

    @property
    def segments(self) -> list[Segment]:
        """The segments in order of their first sonar."""
        return [Segment(start, length, self.echo[start])
                for start, length in self._segment(self.jump_m)]

    def bearing(self, i: float) -> float:
        return wrap(self.angle_min + i * self.increment)

    def _segment(self, jump_m: float) -> list[tuple[int, int]]:
        n, r, echo = self.n, self.r, self.echo
        if n == 0:
            return []
        # a segment ends at each index in `cut`: i and its counter-clockwise neighbour differ
        cut = [i for i, (e, e_next, v, v_next)
               in enumerate(zip(echo, echo[1:] + echo[:1], r, r[1:] + r[:1]))
               if e != e_next or (e and abs(v - v_next) > jump_m)]
        if not cut:
            return [(0, n)]
        # segment k runs from cut[k] + 1 to cut[k + 1]; their starts rise with k, but for the
        # one after the last cut, which starts at sonar 0 if that cut is the ring's last sonar
        spans = [(a + 1, b - a) for a, b in itertools.pairwise(cut)]
        a, b = cut[-1], cut[0]
        last = ((a + 1) % n, (b - a) % n or n)
        return [last, *spans] if last[0] == 0 else [*spans, last]

    def nearest_object(self) -> RingFeature | None:
        """The echo segment with the smallest single reading (of those, the one whose first
        sonar comes first): its edges' bearings, its centre's and the reading there. Found
        from the least reading outwards to the cuts on either side, not by segmenting the
        whole ring (the same segment: `segments`' that holds it)."""
        n, r = self.n, self.r
        least = min(r, default=math.inf)
        if least == math.inf:   # no echo (every reading without one is +inf)
            return None
        first = r.index(least)
        spans = [self._span_of(i) for i in range(first, n) if r[i] == least]
        start, length = min(spans)
        mid = (length - 1) / 2.0
        lo, hi = (start + math.floor(mid)) % n, (start + math.ceil(mid)) % n
        return RingFeature(
            angle_center=self.bearing(start + mid),
            angle_left=self.bearing(start + length - 1),
            angle_right=self.bearing(start),
            dist_center=(r[lo] + r[hi]) / 2.0,
        )

    def _span_of(self, i: int) -> tuple[int, int]:
        """(start, length) of the segment holding sonar i, which has an echo: `_segment`'s
        cut rule (a neighbour without an echo, or more than jump_m away) walked from i."""
        n, r, echo, jump = self.n, self.r, self.echo, self.jump_m
        start = end = i
        length = 1
        while length < n:   # back to the cut before the segment
            a = (start - 1) % n
            if not echo[a] or abs(r[a] - r[start]) > jump:
                break
            start, length = a, length + 1
        while length < n:   # on to the cut after it
            b = (end + 1) % n
            if not echo[b] or abs(r[end] - r[b]) > jump:
                break
            end, length = b, length + 1
        if length == n:   # the whole ring: one cut (after `end`), or none (then from sonar 0)
            b = (end + 1) % n
            if echo[b] and not abs(r[end] - r[b]) > jump:
                return 0, n
        return start, length

    def holes(self) -> list[tuple[int, int]]:
        """Every hole as (right jamb sonar a, left jamb sonar b), in order of a."""
        out = []
        n, r, echo, jump = self.n, self.r, self.echo, self.jump_m
        for a in range(n):  # a: the right jamb, with a depth edge on its counter-clockwise side
            if not echo[a] or not r[(a + 1) % n] - r[a] > jump:
                continue
            for k in range(2, (n + 1) // 2):  # b = a + k: the left jamb, less than pi away
                b = (a + k) % n
                if not echo[b] or not r[(b - 1) % n] - r[b] > jump:
                    continue
                if self._is_hole(a, b, k):
                    out.append((a, b))
        return out

    def edges(self) -> list[int]:
        """Sonars with an echo and a depth step away from them on at least one side."""
        n, r, echo, jump = self.n, self.r, self.echo, self.jump_m
        return [i for i in range(n) if echo[i]
                and (r[(i + 1) % n] - r[i] > jump or r[(i - 1) % n] - r[i] > jump)]

    def point(self, i: int) -> tuple[float, float]:
        """Sonar i's echo point (m, base frame: x forward, y left)."""
        return self._point(i)

    def _is_hole(self, a: int, b: int, k: int) -> bool:
        """Whether every sonar between jambs a and b = a + k sees beyond the line joining the
        jambs (by more than jump_m) and the jambs are close enough."""
        xa, ya = self._point(a)
        xb, yb = self._point(b)
        dx, dy = xb - xa, yb - ya
        if math.hypot(dx, dy) > self.max_hole_width_m:
            return False
        for j in range(1, k):
            i = (a + j) % self.n
            if self.echo[i]:
                th = self.angle_min + i * self.increment
                ux, uy = math.cos(th), math.sin(th)
                denom = ux * dy - uy * dx  # range along the ray to the jamb line
                along = (xa * dy - ya * dx) / denom if abs(denom) > 1e-12 else math.inf
                if not self.r[i] > along + self.jump_m:
                    return False
        return True

    def _point(self, i: int) -> tuple[float, float]:
        a = self.angle_min + i * self.increment
        return self.r[i] * math.cos(a), self.r[i] * math.sin(a)


class RingCache:
    """The ring of the latest scan message, shared by the sonar programs of one step."""

    def __init__(self) -> None:
        self._key: tuple | None = None
        self._ring: Ring | None = None

    def get(self, msg, jump_m: float, max_hole_width_m: float) -> Ring:
        # Keyed by the scan's values (24 numbers), not the message's identity, so a caller that
        # refills one message object online still gets a fresh ring.
        ranges = msg.ranges
        # a decoded scan's numpy array: one C call to Python floats (the values Ring takes)
        ranges = tuple(ranges.tolist() if hasattr(ranges, "tolist") else ranges)
        key = (ranges, msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max,
               jump_m, max_hole_width_m)
        if key != self._key or self._ring is None:
            self._ring = Ring(*key)
            self._key = key
        return self._ring


RING_CACHE = RingCache()

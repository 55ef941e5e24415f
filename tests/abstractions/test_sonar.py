"""Sonar programs: scans with known objects and gaps give their angles and distances."""

import math

import numpy as np
import pytest

from sas_pipe.programs.program import as_message
from sas_pipe.programs.registry import SENSORS
from sas_pipe.programs.sonar_ring import Ring, wrap

INC = 2 * math.pi / 24
INF = math.inf


def scan(ranges):
    return as_message({"ranges": list(ranges), "angle_min": 0.0, "angle_increment": INC,
                       "range_min": 0.05, "range_max": 5.0})


def run(name, ranges):
    prog = SENSORS[name]()
    prog.update("sonar", scan(ranges))
    f = prog.features()
    return {k.split(".")[-1]: v for k, v in f.items()}


def test_doorway_gap_in_a_wall_gives_its_jamb_bearings_and_midpoint():
    # A wall at 2 m on sonars 20..4 (through forward), nothing through the doorway at 1, 2.
    r = [INF] * 24
    for i in (21, 22, 23, 0, 3, 4, 5):
        r[i] = 2.0
    got = run("sonar_hole", r)
    # Jambs: sonar 0 (0 rad, 2 m) on the right, sonar 3 (45 deg, 2 m) on the left.
    assert got["angle_right"] == pytest.approx(0.0)
    assert got["angle_left"] == pytest.approx(3 * INC)
    assert got["angle_center"] == pytest.approx(1.5 * INC)
    assert got["dist_center"] == pytest.approx(2.0 * math.cos(1.5 * INC))


def test_gap_with_far_echoes_and_unequal_jambs():
    r = [INF] * 24
    r[5], r[6], r[7], r[8] = 1.0, 4.0, 4.2, 2.0  # jambs at 5 (1 m) and 8 (2 m)
    got = run("sonar_hole", r)
    p_right = 1.0 * np.array([math.cos(5 * INC), math.sin(5 * INC)])
    p_left = 2.0 * np.array([math.cos(8 * INC), math.sin(8 * INC)])
    mid = (p_right + p_left) / 2
    assert got["angle_right"] == pytest.approx(5 * INC)
    assert got["angle_left"] == pytest.approx(8 * INC)
    assert got["angle_center"] == pytest.approx(math.atan2(mid[1], mid[0]))
    assert got["dist_center"] == pytest.approx(float(np.hypot(*mid)))


def test_gap_across_the_back_wraps_to_minus_pi_pi():
    r = [1.5] * 24
    r[12] = r[13] = INF  # bearings pi and pi + 15 deg: jambs at 11 and 14
    got = run("sonar_hole", r)
    assert got["angle_right"] == pytest.approx(11 * INC)
    assert got["angle_left"] == pytest.approx(wrap(14 * INC))
    assert abs(got["angle_center"]) == pytest.approx(math.pi - 0.5 * INC)


def test_wide_open_space_between_walls_is_not_a_hole():
    r = [INF] * 24
    r[0] = r[1] = 2.0
    r[12] = r[13] = 2.0  # two walls 4 m apart: a gap, but far too wide for an opening
    assert set(run("sonar_hole", r).values()) == {None}


def test_no_hole_in_a_closed_room_or_an_empty_one():
    assert set(run("sonar_hole", [2.0] * 24).values()) == {None}
    assert set(run("sonar_hole", [INF] * 24).values()) == {None}


def test_nearest_object_gives_its_edges_centre_and_distance():
    r = [INF] * 24
    r[9], r[10], r[11] = 1.2, 1.0, 1.1  # an object behind-left
    r[2], r[3] = 3.0, 3.0  # a farther one
    got = run("sonar_object", r)
    assert got == pytest.approx({"angle_center": 10 * INC, "angle_left": 11 * INC,
                                 "angle_right": 9 * INC, "dist_center": 1.0})


def test_object_with_an_even_number_of_sonars_and_a_depth_jump():
    r = [4.0] * 24
    r[22], r[23] = 1.0, 1.4  # nearer than the wall by more than the jump: its own object
    got = run("sonar_object", r)
    assert got["angle_right"] == pytest.approx(wrap(22 * INC))
    assert got["angle_left"] == pytest.approx(wrap(23 * INC))
    assert got["angle_center"] == pytest.approx(wrap(22.5 * INC))
    assert got["dist_center"] == pytest.approx(1.2)


def test_no_object_without_echoes_and_readings_at_max_range_are_no_echo():
    assert set(run("sonar_object", [INF] * 24).values()) == {None}
    assert set(run("sonar_object", [5.0] * 24).values()) == {None}


def test_segmentation_splits_at_echo_changes_and_depth_jumps():
    r = [INF] * 24
    r[0:4] = [1.0, 1.1, 2.0, 2.1]
    ring = Ring(r, 0.0, INC, 0.05, 5.0, jump_m=0.5)
    assert [(s.start, s.length, s.echo) for s in ring.segments] == [
        (0, 2, True), (2, 2, True), (4, 20, False)]


def _nearest_by_segments(ring):
    """nearest_object as the whole ring's segmentation gives it: of the echo segments in order
    of their first sonar, the first with the smallest reading."""
    best, best_r = None, INF
    for s in ring.segments:
        end = s.start + s.length
        readings = ring.r[s.start:end] if end <= ring.n else ring.r[s.start:] + ring.r[:end - 24]
        if s.echo and min(readings) < best_r:
            best, best_r = s, min(readings)
    if best is None:
        return None
    mid = (best.length - 1) / 2.0
    lo, hi = (best.start + math.floor(mid)) % 24, (best.start + math.ceil(mid)) % 24
    return (ring.bearing(best.start + mid), ring.bearing(best.start + best.length - 1),
            ring.bearing(best.start), (ring.r[lo] + ring.r[hi]) / 2.0)


def test_nearest_object_is_the_segmentations_bit_for_bit():
    """Walked out from the least reading, on rings with ties between segments, wrap-around
    segments, one cut, no cut, no echo at all and readings at the limits."""
    rng = np.random.default_rng(3)
    cases = [[1.0] * 24, [INF] * 24, [1.0] * 23 + [2.0], [2.0] + [1.0] * 23,
             [1.0, 1.0] + [INF] * 20 + [1.0, 1.0], [0.5] + [3.0] * 22 + [0.5]]
    for _ in range(400):
        r = rng.choice([0.02, 0.5, 0.9, 1.0, 1.3, 2.0, 4.9, 5.0, INF], 24)
        jitter = rng.random(24) < 0.5
        cases.append(np.where(jitter, r + rng.normal(0.0, 0.3, 24), r).tolist())
    found = 0
    for r in cases:
        ring = Ring(r, -math.pi, INC, 0.05, 5.0, jump_m=0.5)
        got = ring.nearest_object()
        want = _nearest_by_segments(ring)
        if want is None:
            assert got is None, r
            continue
        found += 1
        assert (got.angle_center, got.angle_left, got.angle_right, got.dist_center) == want, r
        assert all(math.copysign(1, a) == math.copysign(1, b)
                   for a, b in zip((got.angle_center, got.angle_left, got.angle_right), want))
    assert found > 300


def test_the_room_behind_two_near_things_is_not_a_hole():
    # Near echoes at 0 and 60 deg (0.5 m), nothing echoes anywhere else: the "gap" from 60 deg
    # round the back to 0 spans more than half the ring, the one between them (15..45) is a hole.
    r = [INF] * 24
    r[0], r[4] = 0.5, 0.5
    got = run("sonar_hole", r)
    assert got["angle_right"] == pytest.approx(0.0)
    assert got["angle_left"] == pytest.approx(4 * INC)
    r[1:4] = [0.5, 0.5, 0.5]  # close the front gap: only the room behind is left
    assert set(run("sonar_hole", r).values()) == {None}


def test_a_refilled_scan_object_is_segmented_again():
    m = scan([INF] * 24)
    prog = SENSORS["sonar_object"]()
    prog.update("sonar", m)
    assert prog.features()["s.sonar_object.dist_center"] is None
    m.ranges[5] = 1.25
    prog.update("sonar", m)
    assert prog.features()["s.sonar_object.dist_center"] == 1.25


# --- the hole kept over time -------------------------------------------------------------------
# A 2-D room, ray-cast independently of the program: a wall 0.10 m thick centred on x = 1.5
# with a 0.90 m doorway (y in [-0.45, 0.45]), a room behind the robot and one beyond the wall,
# both closed by walls (so every sonar echoes off something). Boxes: (x0, x1, y0, y1).
BOXES = [(1.45, 1.55, -2.0, -0.45), (1.45, 1.55, 0.45, 2.0),      # the door wall and jambs
         (-1.0, 4.0, 2.0, 2.1), (-1.0, 4.0, -2.1, -2.0),           # side walls
         (-1.1, -1.0, -2.1, 2.1), (4.0, 4.1, -2.1, 2.1)]           # back and far walls


def ray_box(ox, oy, dx, dy, box) -> float:
    """Distance along the ray (ox, oy) + s (dx, dy), s >= 0, to an axis-aligned box (slabs)."""
    lo, hi = 0.0, math.inf
    for o, d, a, b in ((ox, dx, box[0], box[1]), (oy, dy, box[2], box[3])):
        if abs(d) < 1e-12:
            if not a <= o <= b:
                return math.inf
            continue
        t0, t1 = sorted(((a - o) / d, (b - o) / d))
        lo, hi = max(lo, t0), min(hi, t1)
    return lo if lo <= hi else math.inf


def room_scan(x: float, y: float, yaw: float = 0.0) -> list[float]:
    out = []
    for i in range(24):
        th = yaw + i * INC
        d = min(ray_box(x, y, math.cos(th), math.sin(th), b) for b in BOXES)
        out.append(d if d < 5.0 else INF)
    return out


def test_the_hole_is_kept_with_its_jambs_as_the_robot_drives_through_the_doorway():
    """From the room, through the doorway, past the wall: the jambs keep their identity (the
    right one only ever swings clockwise, the left one counter-clockwise), and angle_center
    points through the opening even where the jambs' midpoint is under the robot."""
    from sas_pipe.programs.sensors.sonar_hole import hole_geometry

    prog = SENSORS["sonar_hole"]()
    prev = None
    for k in range(26):
        x, y = 0.2 + 0.05 * k, 0.1          # 1.3 m before the wall centre to 0.05 m past it
        prog.update("sonar", scan(room_scan(x, y)))
        got = {c.split(".")[-1]: v for c, v in prog.features().items()}
        assert got["angle_center"] is not None, k
        # the true jamb corners nearest the robot, in its frame (it faces +x)
        right = (1.45 - x if x < 1.45 else min(1.55, x) - x, -0.45 - y)
        left = (1.45 - x if x < 1.45 else min(1.55, x) - x, 0.45 - y)
        assert abs(wrap(got["angle_right"] - math.atan2(right[1], right[0]))) < INC, k
        assert abs(wrap(got["angle_left"] - math.atan2(left[1], left[0]))) < INC, k
        # the aim point of the true corners (it is never more than atan(0.1 / 0.45) = 12.5
        # degrees off forward: the robot drives 0.1 m left of the opening's centre)
        aim = hole_geometry(right, left).angle_center
        assert abs(aim) < math.radians(12.6)
        assert abs(wrap(got["angle_center"] - aim)) < math.radians(10), (k, got, aim)
        if prev is not None:
            assert wrap(got["angle_right"] - prev["angle_right"]) <= 1e-9
            assert wrap(got["angle_left"] - prev["angle_left"]) >= -1e-9
        prev = got
    # at the end the base is between the jambs: their midpoint is 0.1 m from it, beside it
    assert got["dist_center"] < 0.15 and got["angle_right"] < -math.radians(80)


def test_the_hole_ahead_is_acquired_not_the_nearest():
    r = [2.5] * 24
    r[1] = r[2] = INF            # a gap ahead-left between sonars 0 and 3, 2.5 m away
    r[11], r[12], r[13], r[14] = 1.0, 4.0, 4.0, 1.0   # a nearer one behind, 1 m away
    got = run("sonar_hole", r)
    assert got["angle_right"] == pytest.approx(0.0) and got["angle_left"] == pytest.approx(3 * INC)


def test_a_hole_whose_jambs_vanish_is_kept_a_few_scans_then_dropped():
    from sas_pipe.programs.sensors.sonar_hole import MAX_COAST_SCANS

    prog = SENSORS["sonar_hole"]()
    doorway = room_scan(0.8, 0.0)
    prog.update("sonar", scan(doorway))
    kept = prog.features()
    assert kept["s.sonar_hole.angle_center"] is not None
    for _ in range(MAX_COAST_SCANS):
        prog.update("sonar", scan([2.0] * 24))    # a closed ring: no edge anywhere
        assert prog.features() == kept
    prog.update("sonar", scan([2.0] * 24))
    assert set(prog.features().values()) == {None}
    prog.update("sonar", scan(doorway))
    assert prog.features() == kept
    prog.reset()
    assert set(prog.features().values()) == {None}


def test_hole_geometry_aims_through_the_hole_once_closer_than_half_its_width():
    from sas_pipe.programs.sensors.sonar_hole import hole_geometry

    far = hole_geometry((2.0, -0.45), (2.0, 0.45))
    assert far.angle_center == pytest.approx(0.0) and far.dist_center == pytest.approx(2.0)
    # between the jambs, 0.2 m right of the centre: the aim point is 0.45 m ahead of the base
    inside = hole_geometry((0.0, -0.25), (0.0, 0.65))
    assert inside.angle_center == pytest.approx(math.atan2(0.2, 0.45))
    assert inside.angle_right == pytest.approx(-math.pi / 2)
    # off to one side and 0.3 m before the jamb line: 0.15 m slid through
    side = hole_geometry((0.3, 0.55), (0.3, 1.45))
    assert side.angle_center == pytest.approx(math.atan2(1.0, 0.45))

"""Sonar programs: scans with known objects and gaps give their angles and distances."""

import math

import numpy as np
import pytest

from sas_pipe.abstractions.program import as_message
from sas_pipe.abstractions.registry import SENSORS
from sas_pipe.abstractions.sonar_ring import Ring, wrap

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

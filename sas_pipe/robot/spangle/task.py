"""The task's conditions, defined once: what the demonstrator waits for before each phase and
segment change, and what evaluate's goal tests judge (sas_pipe/robot/goals.py imports these).

Everything here is a function of the simulator's state or of the robot's own sensors (touch,
beam, joint encoders, the latch), never of time. Geometry comes from the world and robot
modules, so a changed door or robot changes these conditions with it.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from sas_pipe.robot.spangle.robot import (
    BASE_HEIGHT_M,
    FINGER_LENGTH_M,
    GRASP_FROM_WRIST_M,
    ROBOT_HALF_WIDTH_M,
    wrap_angle,
)
from sas_pipe.robot.spangle.world import (
    DOOR_THICKNESS_M,
    DOOR_WIDTH_M,
    PANEL_FROM_HINGE_M,
    WALL_THICKNESS_M,
    WorldLayout,
)

# --- approach -------------------------------------------------------------------------------
APPROACH_TOL_M = 0.004           # base this close to the approach distance along x
APPROACH_HEADING_TOL_RAD = 0.03  # and facing the door normal this closely

# --- grasp ----------------------------------------------------------------------------------
# Closed on the 0.03 m hub the opening is ~0.030 m; shut on nothing it is 0. Above this the
# fingers have not closed on it.
GRASP_CLOSED_M = 0.033
# Closed on nothing the opening falls below the hub's width less the pads' compliance.
GRASP_MIN_OPENING_M = 0.02

# --- reposition: the arm held in the push pose ------------------------------------------------
# The push is a straight drive of the base with the arm held still (a navigation skill, as in
# the paper), so what the push needs from reposition is a pose of the arm relative to the base:
# fingers shut, the fingertips at push height, ahead of the base and far enough to its left (the
# hinge side) that, driven straight along the traverse line, they still press the panel's face
# when the door reaches the pass angle (`push_min_left`); further right they slide off its free
# edge before that and the door stops short.
PUSH_HEIGHT_M = 0.40         # the fingertips push the panel at this height (the hub is >= 0.56)
PUSH_FORWARD_M = 0.62        # the demonstrator's pose: fingertips this far ahead of base_link
PUSH_LEFT_MARGIN_M = 0.025   # ... and this much further left than push_min_left
TIP_CONTACT_M = 0.01         # the fingertip point is this far off a face it touches (pad half-width)
# The goal's tolerances, relative to base_link (docs/record.md quotes the demonstrations' spread,
# tests/record/test_world_conditions.py prints it and the push's outcome from scripted poses).
PUSH_READY_LEFT_M = (0.005, 0.08)      # fingertips' left offset minus push_min_left
PUSH_READY_FORWARD_M = (0.45, 0.68)    # ahead of base_link: in front of the base, within reach
PUSH_READY_HEIGHT_TOL_M = 0.05

# --- push and traverse ----------------------------------------------------------------------
JAMB_CLEARANCE_M = 0.06      # the robot's side passes the latch-side jamb this far off
PASS_MARGIN_M = 0.04         # and the open panel's free edge this far off
TIP_CLEAR_M = 0.02           # the push lets go: fingertips this far below the free edge's y
TRAVERSE_PAST_M = 0.90       # traverse ends with base_link this far past the wall plane
FINGERTIP_FROM_WRIST_M = GRASP_FROM_WRIST_M + FINGER_LENGTH_M / 2


def traverse_line_y(layout: WorldLayout) -> float:
    """The y of the line the base follows through the doorway: its side JAMB_CLEARANCE_M off the
    latch-side jamb, so the panel needs to open least (it swings towards the hinge side)."""
    return layout.door_y_m - DOOR_WIDTH_M / 2 + JAMB_CLEARANCE_M + ROBOT_HALF_WIDTH_M


def free_edge_y(layout: WorldLayout, door_angle: float) -> float:
    """y of the open panel's free edge on its room-side face (the part nearest the corridor)."""
    _, hy = layout.hinge_xy
    length = layout.panel_width_m + PANEL_FROM_HINGE_M
    return hy - DOOR_THICKNESS_M * math.sin(door_angle) - length * math.cos(door_angle)


def free_edge_xy(layout: WorldLayout, door_angle: float) -> tuple[float, float]:
    """(x, y) of the open panel's free edge on its room-side face."""
    hx, _ = layout.hinge_xy
    length = layout.panel_width_m + PANEL_FROM_HINGE_M
    x = hx + length * math.sin(door_angle) - DOOR_THICKNESS_M * math.cos(door_angle)
    return x, free_edge_y(layout, door_angle)


@functools.lru_cache(maxsize=64)   # a layout's pass angle never changes; the push asks every step
@functools.lru_cache(maxsize=64)
def pass_angle(layout: WorldLayout) -> float:
    """The smallest door angle at which the robot, on `traverse_line_y`, passes the open panel
    with PASS_MARGIN_M to spare (bisection: free_edge_y rises with the angle up to pi/2)."""
    need = traverse_line_y(layout) + ROBOT_HALF_WIDTH_M + PASS_MARGIN_M
    lo, hi = 0.0, math.pi / 2
    if free_edge_y(layout, hi) < need:
        raise ValueError("the doorway is too narrow for the robot")
    for _ in range(50):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if free_edge_y(layout, mid) < need else (lo, mid)
    return hi


@functools.lru_cache(maxsize=64)
def push_min_left(layout: WorldLayout) -> float:
    """The least left offset (m, from base_link's centre line, the base on the traverse line
    facing +x) at which fingertips driven straight along +x still touch the panel's face at the
    pass angle. A point on the line y = hy - c meets the face (offset by TIP_CONTACT_M) at the
    radius (c - t sin a) / cos a from the hinge at door angle a, t the face offset; it slides
    off the free edge at the pass angle once that exceeds the panel's length."""
    _, hy = layout.hinge_xy
    a = pass_angle(layout)
    length = layout.panel_width_m + PANEL_FROM_HINGE_M
    c_max = length * math.cos(a) + (DOOR_THICKNESS_M + TIP_CONTACT_M) * math.sin(a)
    return (hy - c_max) - traverse_line_y(layout)


def in_base_frame(robot, point) -> np.ndarray:
    """A world point in base_link's frame (x forward, y left, z up)."""
    pos, rot = robot.link_matrix("base_link")
    return rot.T @ (np.asarray(point, float) - pos)


def _along_wrist_x(robot, distance_m: float) -> np.ndarray:
    """The wrist's origin + its x axis x distance_m: `pos + rot[:, 0] * distance_m` of
    link_matrix, value by value on the pose's floats (the same operations; one array made
    instead of five, every control step's goal test)."""
    pos, orn = robot.link_frame("wrist")
    r = robot.p.getMatrixFromQuaternion(orn)   # row-major: the x axis is r[0], r[3], r[6]
    return np.array([pos[0] + r[0] * distance_m, pos[1] + r[3] * distance_m,
                     pos[2] + r[6] * distance_m])


def fingertip_point(robot) -> np.ndarray:
    """World point between the fingertips (the wrist's x axis points along the fingers)."""
    return _along_wrist_x(robot, FINGERTIP_FROM_WRIST_M)


def grasp_point(robot) -> np.ndarray:
    """World point between the finger pads at mid-length (where the beam crosses)."""
    return _along_wrist_x(robot, GRASP_FROM_WRIST_M)


# --- the conditions -------------------------------------------------------------------------
def approach_reached(base_x: float, yaw: float, x_goal: float) -> bool:
    return bool(abs(x_goal - base_x) < APPROACH_TOL_M
                and abs(wrap_angle(-yaw)) < APPROACH_HEADING_TOL_RAD)


def grasped(opening_m: float, beam: bool, pads_touching: tuple[bool, bool]) -> bool:
    """Closed with the handle between the fingers: the fingers have closed (opening below
    GRASP_CLOSED_M but held apart by something, above GRASP_MIN_OPENING_M), the beam across
    them is broken and both pads feel it."""
    return bool(GRASP_MIN_OPENING_M < opening_m < GRASP_CLOSED_M and beam and all(pads_touching))


def pads_touching(reading) -> tuple[bool, bool]:
    """(left, right) finger pad contact from a sensors.ContactReading."""
    from sas_pipe.robot.spangle.constants import CONTACT_SENSORS

    return tuple(reading.in_contact[CONTACT_SENSORS.index(f"finger_{side}")]
                 for side in ("left", "right"))


def push_ready(layout: WorldLayout, tips_in_base, opening_m: float) -> bool:
    """The arm in the push pose: fingers shut, the fingertips (in base_link's frame) at push
    height, in front of the base and left of it by PUSH_READY_LEFT_M past push_min_left."""
    f, left, z = (float(v) for v in tips_in_base)
    lo, hi = PUSH_READY_LEFT_M
    return bool(opening_m < GRASP_MIN_OPENING_M
                and PUSH_READY_FORWARD_M[0] <= f <= PUSH_READY_FORWARD_M[1]
                and lo <= left - push_min_left(layout) <= hi
                and abs(z + BASE_HEIGHT_M - PUSH_HEIGHT_M) <= PUSH_READY_HEIGHT_TOL_M)


def let_go_of_door(layout: WorldLayout, door_angle: float, tips) -> bool:
    """The fingertips below the open panel's free edge (y) by TIP_CLEAR_M: driven on along +x
    they pass the panel without touching it."""
    return bool(float(tips[1]) < free_edge_y(layout, door_angle) - TIP_CLEAR_M)


def past_free_edge(layout: WorldLayout, door_angle: float, tips) -> bool:
    """The fingertips beyond the open panel's free edge along x by TIP_CLEAR_M."""
    return bool(float(tips[0]) > free_edge_xy(layout, door_angle)[0] + TIP_CLEAR_M)


def push_done(layout: WorldLayout, door_angle: float, tips) -> bool:
    """What traverse needs: the door open to the pass angle, and the robot has let go of it."""
    return door_passable(layout, door_angle) and let_go_of_door(layout, door_angle, tips)


def door_passable(layout: WorldLayout, door_angle: float) -> bool:
    return bool(door_angle >= pass_angle(layout))


def traversed(layout: WorldLayout, base_x: float) -> bool:
    return bool(base_x > layout.wall_x_m + TRAVERSE_PAST_M)


def through_the_door(layout: WorldLayout, base_x: float, door_angle: float) -> bool:
    """Success of a whole demonstration: the door open and the whole base past the wall."""
    return bool(door_angle > 0.9 and base_x > layout.wall_x_m + WALL_THICKNESS_M / 2 + 0.45)

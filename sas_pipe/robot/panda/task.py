"""The task's conditions, each defined once: the demonstrator ends a skill exactly when its
condition holds, and the goal tests (goals.py) are the same conditions, so a test judges the
task, not the demonstrator's route to it.

| skill | goal |
| --- | --- |
| reach | the fingertip point within REACH_TOL_M of the push-ready point: PUSH_BACKOFF_M behind the puck's centre on the line from the target through the puck, at PUSH_HEIGHT_M |
| push | the puck's centre within PUSH_TOL_M of the target's (on the floor) |
| retreat | the fingertip point RETREAT_HEIGHT_M above the floor, the puck still within RETREAT_PUCK_TOL_M of the target |
"""

from __future__ import annotations

import numpy as np

from sas_pipe.robot.panda import constants as K

PUSH_HEIGHT_M = 0.025            # the fingertip point's height when pushing (mid puck)
PUSH_BACKOFF_M = K.PUCK_RADIUS_M + 0.03   # from the puck's centre to the fingertip point
REACH_TOL_M = 0.015
PUSH_TOL_M = 0.02
RETREAT_HEIGHT_M = 0.2
RETREAT_PUCK_TOL_M = 0.03


def push_direction(puck_xy: np.ndarray, target_xy: np.ndarray) -> np.ndarray:
    """Unit vector from the puck to the target (x, y)."""
    d = np.asarray(target_xy, float) - np.asarray(puck_xy, float)
    n = float(np.hypot(*d))
    return d / n if n > 1e-9 else np.array([1.0, 0.0])


def push_ready_point(puck_xy: np.ndarray, target_xy: np.ndarray) -> np.ndarray:
    """Where the fingertip point waits to push (x, y, z)."""
    xy = np.asarray(puck_xy, float) - PUSH_BACKOFF_M * push_direction(puck_xy, target_xy)
    return np.array([xy[0], xy[1], PUSH_HEIGHT_M])


def reach_residual(hand: np.ndarray, puck_xy, target_xy) -> float:
    return max(0.0, float(np.linalg.norm(hand - push_ready_point(puck_xy, target_xy)))
               - REACH_TOL_M)


def push_residual(puck_xy, target_xy) -> float:
    return max(0.0, float(np.hypot(*(np.asarray(puck_xy) - target_xy))) - PUSH_TOL_M)


def retreat_residual(hand: np.ndarray, puck_xy, target_xy) -> float:
    return (max(0.0, RETREAT_HEIGHT_M - float(hand[2]))
            + max(0.0, float(np.hypot(*(np.asarray(puck_xy) - target_xy))) - RETREAT_PUCK_TOL_M))


def residual(skill: str, hand: np.ndarray, puck_xy, target_xy) -> float:
    """How far from the skill's goal (m; 0 when it holds)."""
    if skill == "reach":
        return reach_residual(hand, puck_xy, target_xy)
    if skill == "push":
        return push_residual(puck_xy, target_xy)
    return retreat_residual(hand, puck_xy, target_xy)

"""Each segment's goal test, as the demonstrator checks it, on the simulator's true state.

The demonstrator (sas_pipe/record/demonstrator.py) ends a segment when its goal holds; it
checks the goal inside its controllers, partly gated by its own phases. Here each test is the
same condition on the state alone, so it can judge any controller:

| segment | goal (demonstrator's thresholds) |
| --- | --- |
| approach | base within 0.004 m of the approach distance along x (`approach_goal()`), heading within 0.03 rad of the door normal |
| grasp | gripper opening < 0.036 m with a finger pad touching the handle |
| turn | the latch has released (handle turned to pi/4) |
| reposition | all four arm joints within 0.02 rad of the push pose (the demonstrator's final arm target, from the log) |
| push | door open > 1.0 rad, or the base within 0.05 m of the wall plane |
| traverse | base 0.75 m past the wall plane |

The grasp test adds "touching the handle" to the demonstrator's "closed" because the
demonstrator only closes once it is at the hub (its phase says so); a policy closing elsewhere
must not count. One pad, not both: when the demonstrator's test holds, the second pad often
touches the 0.03 m hub only a step or two later, or (seeds 13 and 17) not before the segment
ends. The demonstrator's 0.8 s is a wait since it began to close (its own timing), not a
hold time. `residual()` is a
distance to the goal (0 when reached), for graded comparison.
"""

from __future__ import annotations

import math

import numpy as np

from sas_pipe.constants import FINGER_JOINTS, SEGMENTS
from sas_pipe.record.episode import Episode
from sas_pipe.record.robot import wrap_angle

APPROACH_TOL_M = 0.004
APPROACH_HEADING_TOL_RAD = 0.03
GRASP_CLOSED_M = 0.036
SETTLED_TOL_RAD = 0.02
PUSH_DOOR_RAD = 1.0
PUSH_WALL_GAP_M = 0.05
TRAVERSE_PAST_M = 0.75


class GoalTest:
    """`reached(ep)`: the goal holds in the state `ep` is in (call it once per control step).

    push_pose: (4,) the reposition segment's arm target (rad), needed for that segment only.
    """

    def __init__(self, segment: str, push_pose: np.ndarray | None = None):
        if segment not in SEGMENTS:
            raise ValueError(f"unknown segment {segment!r}")
        self.segment = segment
        self.push_pose = None if push_pose is None else np.asarray(push_pose, float)[:4]

    def residual(self, ep: Episode) -> float:
        """How far from the goal (m or rad per segment; grasp: m above closed, plus 1 if no
        finger pad touches the handle; 0 when the goal holds)."""
        robot, world = ep.robot, ep.world
        pos, yaw = robot.base_pose()
        wall = world.layout.wall_x_m
        if self.segment == "approach":
            x_goal, _ = ep.demo.approach_goal()
            return max(0.0, abs(x_goal - pos[0]) - APPROACH_TOL_M) + max(
                0.0, abs(wrap_angle(-yaw)) - APPROACH_HEADING_TOL_RAD)
        if self.segment == "grasp":   # opening above closed, plus 1 if no pad touches
            return (max(0.0, robot.gripper_opening() - GRASP_CLOSED_M)
                    + float(not any(self._touching(ep))))
        if self.segment == "turn":
            return 0.0 if not world.latched else max(0.0, math.pi / 4 - world.handle_angle())
        if self.segment == "reposition":
            err = np.max(np.abs(robot.arm_positions() - self.push_pose))
            return max(0.0, float(err) - SETTLED_TOL_RAD)
        if self.segment == "push":
            return max(0.0, min(PUSH_DOOR_RAD - world.door_angle(),
                                (wall - PUSH_WALL_GAP_M) - pos[0]))
        return max(0.0, wall + TRAVERSE_PAST_M - pos[0])

    @staticmethod
    def _touching(ep: Episode) -> list[bool]:
        """Whether each finger pad is in contact with the handle."""
        return [bool(ep.p.getContactPoints(bodyA=ep.robot.body, bodyB=ep.world.door,
                                           linkIndexA=ep.robot.joint[finger],
                                           linkIndexB=ep.world.handle_link))
                for finger in FINGER_JOINTS]

    def reached(self, ep: Episode) -> bool:
        if self.segment == "grasp":
            return ep.robot.gripper_opening() < GRASP_CLOSED_M and any(self._touching(ep))
        if self.segment == "reposition" and self.push_pose is None:
            raise ValueError("the reposition goal needs the push pose")
        return self.residual(ep) == 0.0

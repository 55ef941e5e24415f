"""Each segment's goal test, on the simulator's state and the robot's own touch and beam sensors.

The conditions are the demonstrator's own (sas_pipe/robot/task.py defines each once; the
demonstrator ends a segment exactly when its condition holds), so a test judges the task, not
the demonstrator's route to it, and can judge any controller:

| segment | goal |
| --- | --- |
| approach | base within APPROACH_TOL_M of the approach distance along x (`approach_goal()`), heading within APPROACH_HEADING_TOL_RAD of the door normal |
| grasp | closed with the handle between the fingers: opening in (GRASP_MIN_OPENING_M, GRASP_CLOSED_M), the beam across the fingers broken, both pads touching |
| turn | the latch has released (handle turned to pi/4) |
| reposition | the arm in the push pose: fingers shut, the fingertips (in base_link's frame) at push height (PUSH_READY_HEIGHT_TOL_M), PUSH_READY_FORWARD_M ahead, and left of the base by PUSH_READY_LEFT_M past `push_min_left` (where, driven straight, they still press the panel at the pass angle) |
| push | the door open to `pass_angle` (wide enough for the robot to pass on the traverse line) and the robot let go of it: the fingertips TIP_CLEAR_M below the open panel's free edge |
| traverse | base TRAVERSE_PAST_M past the wall plane |

`residual()` is a distance to the goal (0 when reached), for graded comparison.

`goal_state(segment, ep)` splits a goal into what evaluate's derived goal tests
(closedloop/goaltests.py) take tolerances for, from where the demonstrations end the segment,
and what stays an event: the approach's base along the hub's axis short of the approach
distance, its lateral offset from the hub's line (which the demonstrator's stop does not test)
and its heading, all events held; the reposition's fingertips in base_link's frame (forward,
left past `push_min_left`, height from push height), the fingers shut the event; every other
segment's goal an event (a grasp closed on the handle, the latch released, the door open to
the pass angle and let go, the base past the wall) with no tolerance to derive.
"""

from __future__ import annotations

import math

import numpy as np

from sas_pipe.robot.spangle import task
from sas_pipe.robot.spangle.constants import SEGMENTS
from sas_pipe.robot.spangle.episode import Episode
from sas_pipe.robot.spangle.robot import wrap_angle
from sas_pipe.robot.spangle.sensors import ContactSensors

# The least tolerance a derived goal test takes per quantity (m, rad): below these a band would
# be narrower than what a stopped base or a held arm settles to (the base coasts ~2 mm after a
# stop; the arm's PID holds to ~3 mm), so it would judge the settling, not the skill.
GOAL_FLOORS: dict[str, dict[str, float]] = {
    "approach": {"along_m": 0.005, "lateral_m": 0.005, "heading_rad": 0.01},
    "reposition": {"forward_m": 0.005, "left_m": 0.005, "height_m": 0.005},
}


def goal_state(segment: str, ep: Episode) -> tuple[dict[str, float], bool]:
    """(the segment's goal quantities in the state `ep` is in, whether its events hold): see
    the module docstring."""
    robot, world = ep.robot, ep.world
    if segment == "approach":
        pos, yaw = robot.base_pose()
        x_goal, y_line = ep.demo.approach_goal()
        return {"along_m": float(x_goal - pos[0]), "lateral_m": float(pos[1] - y_line),
                "heading_rad": float(wrap_angle(yaw))}, True
    if segment == "reposition":
        f, left, z = task.in_base_frame(robot, task.fingertip_point(robot))
        return ({"forward_m": float(f), "left_m": float(left) - task.push_min_left(world.layout),
                 "height_m": float(z) + task.BASE_HEIGHT_M - task.PUSH_HEIGHT_M},
                bool(robot.gripper_opening() < task.GRASP_MIN_OPENING_M))
    return {}, GoalTest(segment).reached(ep)


def _phase_end(phase: str, ep: Episode) -> float:
    """How far the state is from where the demonstrator ends `phase` ("segment.phase", not a
    segment's last), 0 when it would: its own transition conditions (demonstrator.py), as a
    distance (m or rad) or 1.0 for an event that does not hold."""
    from sas_pipe.robot.spangle import demonstrator as D

    robot, world = ep.robot, ep.world
    if phase == "approach.drive":
        pos, _ = robot.base_pose()
        return max(0.0, abs(ep.demo.approach_goal()[0] - pos[0]) - 0.01)
    if phase == "approach.square":
        return max(0.0, abs(wrap_angle(-robot.base_pose()[1])) - 0.012)
    if phase == "grasp.reach":
        pre = world.handle_grasp_point(D.GRASP_DEPTH_M + D.PREGRASP_BACK_M)
        d = float(np.linalg.norm(task.grasp_point(robot) - pre))
        return (max(0.0, d - D.ARRIVED_M["pregrasp"])
                + max(0.0, D.GRIPPER_OPEN_M - 0.005 - robot.gripper_opening()))
    if phase == "grasp.insert":
        hub = world.handle_grasp_point(D.GRASP_DEPTH_M)
        d = float(np.linalg.norm(task.grasp_point(robot) - hub))
        return max(0.0, d - D.ARRIVED_M["hub"]) + float(not ContactSensors(ep.p, robot).beam())
    if phase == "reposition.release":
        r = ContactSensors(ep.p, robot).read()
        return (max(0.0, D.GRIPPER_OPEN_M - 0.01 - robot.gripper_opening())
                + float(bool(r.gripper_touch)))
    if phase == "reposition.backoff":
        back = world.handle_grasp_point(D.GRASP_DEPTH_M + D.BACKOFF_M)
        d = float(np.linalg.norm(task.grasp_point(robot) - back))
        return max(0.0, d - D.ARRIVED_M["backoff"])
    if phase == "push.push":
        return max(0.0, task.pass_angle(world.layout) + ep.cfg.push_past_rad
                   - world.door_angle())
    if phase == "traverse.clear":
        return float(not task.past_free_edge(world.layout, world.door_angle(),
                                             task.fingertip_point(robot)))
    raise ValueError(f"unknown phase {phase!r}")


class PhaseGoal:
    """A demonstrator's phase as a sub-skill (`--segments phases`): its goal is where the
    demonstrator ends it, the next phase's start; a segment's last phase ends with the
    segment's goal test (`phase_goal`)."""

    def __init__(self, phase: str):
        self.phase = phase

    def residual(self, ep: Episode) -> float:
        return _phase_end(self.phase, ep)

    def reached(self, ep: Episode) -> bool:
        return _phase_end(self.phase, ep) == 0.0


def phase_goal(phase: str) -> GoalTest | PhaseGoal:
    """The goal test of a phase "segment.phase" (its segment's, for the segment's last)."""
    from sas_pipe.robot.spangle.demonstrator import PHASES, SEGMENT_PHASES

    if phase not in PHASES:
        raise ValueError(f"unknown phase {phase!r}")
    segment, name = phase.split(".", 1)
    return GoalTest(segment) if name == SEGMENT_PHASES[segment][-1] else PhaseGoal(phase)


class GoalTest:
    """`reached(ep)`: the goal holds in the state `ep` is in (call it once per control step)."""

    def __init__(self, segment: str):
        if segment not in SEGMENTS:
            raise ValueError(f"unknown segment {segment!r}")
        self.segment = segment

    def residual(self, ep: Episode) -> float:
        """How far from the goal (m or rad per segment; grasp: m above closed, plus 1 if the
        beam is clear, plus 1 per pad not touching; reposition: m of fingertip distance outside
        the push-ready box; push: rad short of the pass angle plus m of fingertips above the
        let-go line; 0 when the goal holds)."""
        robot, world = ep.robot, ep.world
        pos, yaw = robot.base_pose()
        lay = world.layout
        if self.segment == "approach":
            x_goal, _ = ep.demo.approach_goal()
            return max(0.0, abs(x_goal - pos[0]) - task.APPROACH_TOL_M) + max(
                0.0, abs(wrap_angle(-yaw)) - task.APPROACH_HEADING_TOL_RAD)
        if self.segment == "grasp":
            if self.reached(ep):
                return 0.0
            r = ContactSensors(ep.p, robot).read()
            opening = robot.gripper_opening()
            return (max(0.0, opening - task.GRASP_CLOSED_M + 1e-4)
                    + max(0.0, task.GRASP_MIN_OPENING_M - opening + 1e-4)
                    + float(not r.gripper_beam) + sum(not t for t in task.pads_touching(r)))
        if self.segment == "turn":
            return 0.0 if not world.latched else max(0.0, math.pi / 4 - world.handle_angle())
        if self.segment == "reposition":
            if self.reached(ep):
                return 0.0
            f, left, z = task.in_base_frame(robot, task.fingertip_point(robot))
            out = lambda v, lo, hi: max(0.0, lo - v, v - hi)
            return (out(float(f), *task.PUSH_READY_FORWARD_M)
                    + out(float(left) - task.push_min_left(lay), *task.PUSH_READY_LEFT_M)
                    + out(float(z) + task.BASE_HEIGHT_M - task.PUSH_HEIGHT_M,
                          -task.PUSH_READY_HEIGHT_TOL_M, task.PUSH_READY_HEIGHT_TOL_M)
                    + max(0.0, robot.gripper_opening() - task.GRASP_MIN_OPENING_M) + 1e-6)
        if self.segment == "push":
            if self.reached(ep):
                return 0.0
            angle = world.door_angle()
            above = float(task.fingertip_point(robot)[1]) - (task.free_edge_y(lay, angle)
                                                             - task.TIP_CLEAR_M)
            return max(0.0, task.pass_angle(lay) - angle) + max(0.0, above) + 1e-6
        return max(0.0, lay.wall_x_m + task.TRAVERSE_PAST_M - pos[0])

    def reached(self, ep: Episode) -> bool:
        robot, world = ep.robot, ep.world
        lay = world.layout
        if self.segment == "approach":
            pos, yaw = robot.base_pose()
            return task.approach_reached(pos[0], yaw, ep.demo.approach_goal()[0])
        if self.segment == "grasp":
            r = ContactSensors(ep.p, robot).read()
            return task.grasped(robot.gripper_opening(), r.gripper_beam, task.pads_touching(r))
        if self.segment == "turn":
            return not world.latched
        if self.segment == "reposition":
            return task.push_ready(lay, task.in_base_frame(robot, task.fingertip_point(robot)),
                                   robot.gripper_opening())
        if self.segment == "push":
            return task.push_done(lay, world.door_angle(), task.fingertip_point(robot))
        return task.traversed(lay, robot.base_pose()[0][0])

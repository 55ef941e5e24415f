"""The goal tests judge the task: every recorded demonstration's own commands, replayed from each
segment's saved start, pass its segment's test, and scripted near misses (closed on nothing,
closed beside the hub, the arm parked where the push cannot use it, the door open less than the
robot needs, the door open but still pressed) fail it."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.closedloop.rollout import apply_logged_command, replay_rollout
from sas_pipe.closedloop.startstate import restore_segment_start
from sas_pipe.robot.spangle import task
from sas_pipe.robot.spangle.constants import SEGMENTS
from sas_pipe.robot.spangle.demonstrator import GRASP_DEPTH_M, PREGRASP_BACK_M, ArmPID
from sas_pipe.robot.spangle.demonstrator import GRIPPER_OPEN_M as OPEN_M
from sas_pipe.robot.spangle.goals import GoalTest
from sas_pipe.robot.spangle.robot import GRASP_FROM_WRIST_M

from ..conftest import RECORDED_SEEDS


@pytest.fixture(scope="module")
def demos(recorded_logs):
    from sas_pipe.evaluate.tasks import load_start_log

    return [load_start_log(str(recorded_logs / f"demo-{seed:06d}.mcap")) for seed in RECORDED_SEEDS]


@pytest.mark.parametrize("segment", SEGMENTS)
def test_every_demonstration_replayed_passes_its_goal(demos, segment):
    for log, track in demos:
        r = replay_rollout(log, track, segment)
        assert r.success, f"{log.demo_id} {segment}: replay missed the goal (residual {r.residual})"
        assert r.residual == 0.0


def _scripted(ep, goal: GoalTest, point, opening_m: float, steps: int,
              tool_m: float = GRASP_FROM_WRIST_M, wrist: float = 0.0) -> bool:
    """For `steps` control steps, drive the arm's tool point (`tool_m` out from the wrist: the
    grasp point by default) to a world point with the demonstrator's own IK and PID, and the
    gripper to `opening_m`; True if the goal held at any step."""
    pid = ArmPID(1.0 / ep.cfg.control_rate_hz)
    for _ in range(steps):
        target = ep.demo.ik(point, wrist, tool_m)
        rate = float(np.clip(4.0 * (opening_m - ep.robot.gripper_opening()), -0.05, 0.05))
        ep.robot.command_base(0.0, 0.0)
        ep.robot.command_arm(pid(target, ep.robot.arm_positions(), 0.5), rate)
        ep.physics(ep.cfg.substeps)
        if goal.reached(ep):
            return True
    return False


def _reach_and_close(ep, goal: GoalTest, point) -> bool:
    """Open in front of `point`, move in along x to it, close there."""
    front = point - np.array([PREGRASP_BACK_M, 0.0, 0.0])
    return any(_scripted(ep, goal, p, opening, n) for p, opening, n in (
        (front, OPEN_M, 80), (point, OPEN_M, 60), (point, 0.0, 80)))


def test_grasp_rejects_closing_on_nothing_in_front_of_the_hub(demos):
    log, _ = demos[0]
    ep = restore_segment_start(log, "grasp")
    try:
        pre = ep.world.handle_grasp_point(GRASP_DEPTH_M + PREGRASP_BACK_M)
        assert not _reach_and_close(ep, GoalTest("grasp"), pre)
        assert ep.robot.gripper_opening() < task.GRASP_MIN_OPENING_M   # it did close
    finally:
        ep.close()


@pytest.mark.parametrize("offset", [(0.0, -0.035, 0.0), (0.0, 0.0, 0.028)])
def test_grasp_rejects_closing_beside_the_hub(demos, offset):
    """Beside it (the fingers pass it on the free-edge side), or too high (one pad on top)."""
    log, _ = demos[0]
    ep = restore_segment_start(log, "grasp")
    try:
        beside = ep.world.handle_grasp_point(GRASP_DEPTH_M) + np.array(offset)
        goal = GoalTest("grasp")
        assert not _reach_and_close(ep, goal, beside)
        assert goal.residual(ep) > 0.0
    finally:
        ep.close()


def test_grasp_accepts_the_scripted_grasp_on_the_hub(demos):
    """The same script, aimed at the hub itself, passes: the near misses fail for where they
    closed, not for how the script moves."""
    log, _ = demos[0]
    ep = restore_segment_start(log, "grasp")
    try:
        assert _reach_and_close(ep, GoalTest("grasp"), ep.world.handle_grasp_point(GRASP_DEPTH_M))
    finally:
        ep.close()


def _pose_point(ep, forward: float, left_past_min: float) -> np.ndarray:
    """World point `forward` ahead of base_link and `left_past_min` left of push_min_left, at
    push height."""
    pos, rot = ep.robot.link_matrix("base_link")
    left = task.push_min_left(ep.world.layout) + left_past_min
    p = pos + rot @ np.array([forward, left, 0.0])
    return np.array([p[0], p[1], task.PUSH_HEIGHT_M])


def test_reposition_rejects_arm_poses_the_push_cannot_use(demos):
    log, _ = demos[0]
    ep = restore_segment_start(log, "reposition")
    try:
        goal = GoalTest("reposition")
        # let go of the handle where it is, and back off along the hub's axis
        wrist = float(ep.robot.arm_positions()[3])
        for depth, n in ((GRASP_DEPTH_M, 30), (GRASP_DEPTH_M + 0.10, 60)):
            assert not _scripted(ep, goal, ep.world.handle_grasp_point(depth), OPEN_M, n,
                                 wrist=wrist)
        tip = task.FINGERTIP_FROM_WRIST_M
        # the push pose with the fingers open
        assert not _scripted(ep, goal, _pose_point(ep, task.PUSH_FORWARD_M, 0.03), OPEN_M, 150,
                             tip)
        # shut, but right of push_min_left: driven straight, the fingertips would slide off
        # the panel's free edge before the pass angle
        assert not _scripted(ep, goal, _pose_point(ep, task.PUSH_FORWARD_M, -0.03), 0.0, 150,
                             tip)
        _, left, _ = task.in_base_frame(ep.robot, task.fingertip_point(ep.robot))
        assert left - task.push_min_left(ep.world.layout) < 0.0      # parked there
        # shut and far enough left, but up at the hub's height
        high = _pose_point(ep, task.PUSH_FORWARD_M, 0.03)
        high[2] += 0.12
        assert not _scripted(ep, goal, high, 0.0, 150, tip)
        # ... and accepts the same arm moved to the push pose
        assert _scripted(ep, goal, _pose_point(ep, task.PUSH_FORWARD_M, 0.03), 0.0, 200, tip)
    finally:
        ep.close()


def test_push_needs_the_robot_to_let_go_of_the_open_door(demos):
    """At the pass angle with the fingertips still on the panel the push has not ended: driving
    on would push the door further during traverse."""
    log, track = demos[0]
    ep = restore_segment_start(log, "push")
    try:
        goal, lay = GoalTest("push"), ep.world.layout
        span = log.spans["push"]
        for step in range(span.first_step, span.last_step + 1):   # the demonstration's drive
            if task.door_passable(lay, ep.world.door_angle()):
                break
            apply_logged_command(ep, track, step)
        assert task.door_passable(lay, ep.world.door_angle())
        contacts = ep.p.getContactPoints(bodyA=ep.robot.body, bodyB=ep.world.door)
        assert contacts and not goal.reached(ep) and goal.residual(ep) > 0.0
    finally:
        ep.close()


def test_push_needs_the_door_open_wide_enough_for_the_robot(demos):
    log, _ = demos[0]
    ep = restore_segment_start(log, "push")
    try:
        goal, lay = GoalTest("push"), ep.world.layout
        need = task.pass_angle(lay)
        # the fingertips let go of the panel (the base moved 0.3 m to the latch side, so they
        # are far below its free edge): the door angle alone decides
        pos, orn = ep.p.getBasePositionAndOrientation(ep.robot.body)
        ep.p.resetBasePositionAndOrientation(ep.robot.body, [pos[0], pos[1] - 0.3, pos[2]], orn)
        for angle, ok in ((1.0, False), (need - 0.01, False), (need + 0.01, True)):
            ep.p.resetJointState(ep.world.door, ep.world.hinge_joint, angle)
            assert task.let_go_of_door(lay, angle, task.fingertip_point(ep.robot))
            assert goal.reached(ep) is ok, angle
        # the free edge then clears the robot's side on the traverse line by the margin
        clear = task.free_edge_y(lay, need) - (task.traverse_line_y(lay)
                                              + task.ROBOT_HALF_WIDTH_M)
        assert clear == pytest.approx(task.PASS_MARGIN_M, abs=1e-6)
    finally:
        ep.close()

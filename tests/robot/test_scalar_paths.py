"""The control step's scalar paths on Python floats against the numpy expressions they replace
(the same IEEE operations, so the same bits): np.clip of one number, the actuator's command,
the gripper servo and the base's limits, and the push goal's cached pass angle."""

from __future__ import annotations

import itertools
import math

import numpy as np

from sas_pipe.robot.spangle import task
from sas_pipe.robot.spangle.actuate import Actuator, RobotCommand
from sas_pipe.robot.spangle.constants import (
    BASE_SPEED_LIMIT_M_S,
    BASE_TURN_LIMIT_RAD_S,
    GRIPPER_SERVO_GAIN_PER_S,
    GRIPPER_VELOCITY_LIMIT_M_S,
)
from sas_pipe.robot.spangle.robot import clip_float, gripper_rate
from sas_pipe.robot.spangle.world import WorldLayout

EDGES = [0.0, -0.0, 1e-300, -1e-300, 0.1, -0.1, 0.3, -0.3, 1.0, -1.0, 2.5, -2.5, math.inf,
         -math.inf, math.nan, 1e308, -1e308]


def _bits(x: float) -> str:
    return float(x).hex() if not math.isnan(x) else "nan"


def test_clip_float_is_np_clip_to_the_bit():
    rng = np.random.default_rng(0)
    values = EDGES + rng.normal(0.0, 1.0, 200).tolist()
    limits = [(0.0, 1.0), (-0.0, 0.0), (0.0, -0.0), (-1.0, 0.0), (-0.3, 0.3), (-math.inf, 0.5),
              (0.1, 0.1)]
    for x, (lo, hi) in itertools.product(values, limits):
        assert _bits(clip_float(x, lo, hi)) == _bits(float(np.clip(x, lo, hi))), (x, lo, hi)
        assert _bits(clip_float(np.float64(x), lo, hi)) == _bits(float(np.clip(x, lo, hi)))


def test_gripper_rate_and_base_limits_as_np_clip():
    rng = np.random.default_rng(1)
    for s, o in zip(EDGES + rng.normal(0.0, 0.05, 100).tolist(),
                    EDGES[::-1] + rng.normal(0.0, 0.05, 100).tolist()):
        old = float(np.clip(GRIPPER_SERVO_GAIN_PER_S * (s - o), -GRIPPER_VELOCITY_LIMIT_M_S,
                            GRIPPER_VELOCITY_LIMIT_M_S))
        assert _bits(gripper_rate(s, o)) == _bits(old)
    for v in EDGES + rng.normal(0.0, 1.0, 100).tolist():
        for limit in (BASE_SPEED_LIMIT_M_S, BASE_TURN_LIMIT_RAD_S):
            assert _bits(clip_float(v, -limit, limit)) == _bits(float(np.clip(v, -limit, limit)))


def _old_command(act: Actuator, levels: np.ndarray, opening: float) -> RobotCommand:
    """Actuator.command as it was: np.clip of the levels, then the servo."""
    from sas_pipe.robot.spangle.actuate import TARGETS

    levels = np.clip(np.asarray(levels, float), act.lo, act.hi)
    cmd = RobotCommand(0.0, 0.0, np.zeros(4), 0.0, act.held_gripper_setpoint_m)
    for value, (kind, i) in zip(levels, TARGETS[act.motor]):
        if kind == "base":
            if i == 0:
                cmd.speed_m_s = float(value)
            else:
                cmd.turn_rad_s = float(value)
        elif kind == "arm":
            cmd.arm_rad_s[i] = value
        else:
            cmd.gripper_setpoint_m = float(value)
    cmd.gripper_m_s = float(np.clip(GRIPPER_SERVO_GAIN_PER_S * (cmd.gripper_setpoint_m - opening),
                                    -GRIPPER_VELOCITY_LIMIT_M_S, GRIPPER_VELOCITY_LIMIT_M_S))
    return cmd


def test_actuator_command_as_before():
    from sas_pipe.robot.spangle.actuate import TARGETS

    rng = np.random.default_rng(2)
    for motor in TARGETS:
        act = Actuator(motor)
        n = len(act.lo)
        rows = [rng.uniform(act.lo - 0.5, act.hi + 0.5) for _ in range(40)]
        rows += [np.full(n, v) for v in EDGES]
        rows += [act.lo.copy(), act.hi.copy(), -act.lo, -act.hi]
        for levels, opening in zip(rows, itertools.cycle([0.0, 0.01, 0.05, math.nan])):
            new, old = act.command(levels, opening), _old_command(act, levels, opening)
            assert _bits(new.speed_m_s) == _bits(old.speed_m_s)
            assert _bits(new.turn_rad_s) == _bits(old.turn_rad_s)
            assert new.arm_rad_s.tobytes() == old.arm_rad_s.tobytes()
            assert _bits(new.gripper_m_s) == _bits(old.gripper_m_s)
            assert _bits(new.gripper_setpoint_m) == _bits(old.gripper_setpoint_m)


def test_pass_angle_cached_is_the_bisection():
    for layout in (WorldLayout(3.0, 0.0, 1.0), WorldLayout(3.4, -0.2, 0.95)):
        first = task.pass_angle(layout)
        assert task.pass_angle(layout) == first
        assert task.pass_angle.__wrapped__(layout) == first


def test_joints_unread_keep_every_later_reading(recorded_logs):
    """observation(topics=) without the joint states topic takes no joint reading (None) but
    draws the encoders' noise all the same: the sonar of that step and every reading of the
    next are the bits of an episode that read everything."""
    from sas_pipe.closedloop.startstate import read_demo_log, restore_segment_start
    from sas_pipe.robot.spangle.constants import TOPIC_SONAR

    log = read_demo_log(recorded_logs / "demo-000000.mcap")
    eps = [restore_segment_start(log, "push") for _ in range(2)]
    try:
        step = log.spans["push"].first_step
        full, few = eps[0].observation(step, ()), eps[1].observation(step, (), {TOPIC_SONAR})
        assert few.joint_position is None and few.joint_velocity is None
        assert full.joint_position is not None and full.sonar_m.tobytes() == few.sonar_m.tobytes()
        nxt = [ep.observation(step + 1, ()) for ep in eps]
        for name in ("joint_position", "joint_velocity", "joint_effort", "sonar_m"):
            assert getattr(nxt[0], name).tobytes() == getattr(nxt[1], name).tobytes(), name
    finally:
        for ep in eps:
            ep.close()


def test_the_wheels_in_one_array_command_drive_as_four_calls_did(recorded_logs):
    """Robot.command_base's one setJointMotorControlArray against the four per-wheel
    setJointMotorControl2 calls it replaced: the same joint states, efforts and base pose, to
    the bit, over 40 control steps of random base commands from the approach's start."""
    from sas_pipe.closedloop.startstate import read_demo_log, restore_segment_start
    from sas_pipe.robot.spangle import robot as rb

    def per_wheel(robot, speed, turn):
        v = clip_float(speed, -BASE_SPEED_LIMIT_M_S, BASE_SPEED_LIMIT_M_S)
        w = clip_float(turn, -BASE_TURN_LIMIT_RAD_S, BASE_TURN_LIMIT_RAD_S)
        left = (v - w * rb.TRACK_WIDTH_M / 2) / rb.WHEEL_RADIUS_M
        right = (v + w * rb.TRACK_WIDTH_M / 2) / rb.WHEEL_RADIUS_M
        for joint, rate in zip(robot._wheel_ids, (left, right, left, right)):
            robot.p.setJointMotorControl2(robot.body, joint, robot.p.VELOCITY_CONTROL,
                                          targetVelocity=rate, force=rb.WHEEL_TORQUE_NM)
        return v, w

    log = read_demo_log(recorded_logs / "demo-000000.mcap")
    traces = []
    for drive in (per_wheel, rb.Robot.command_base):
        ep = restore_segment_start(log, "approach")
        rng = np.random.default_rng(1)
        try:
            trace = []
            for _ in range(40):
                drive(ep.robot, rng.uniform(-0.5, 0.5), rng.uniform(-1.5, 1.5))
                ep.advance()
                state = np.concatenate([*ep.robot.joint_states(),
                                        ep.p.getBasePositionAndOrientation(ep.robot.body)[0]])
                trace.append(state.tobytes())
            traces.append(trace)
        finally:
            ep.close()
    assert traces[0] == traces[1]


def test_fingertip_and_grasp_points_are_the_array_expressions(recorded_logs):
    """task.fingertip_point and grasp_point on the pose's floats against link_matrix's
    `pos + rot[:, 0] * d`, to the bit, at every segment start of the seed-0 recording."""
    from sas_pipe.closedloop.startstate import read_demo_log, restore_segment_start

    log = read_demo_log(recorded_logs / "demo-000000.mcap")
    for segment in log.spans:
        ep = restore_segment_start(log, segment)
        try:
            pos, rot = ep.robot.link_matrix("wrist")
            for point, d in ((task.fingertip_point, task.FINGERTIP_FROM_WRIST_M),
                             (task.grasp_point, task.GRASP_FROM_WRIST_M)):
                got = point(ep.robot)
                assert got.dtype == np.float64 and got.shape == (3,)
                assert got.tobytes() == (pos + rot[:, 0] * d).tobytes(), segment
        finally:
            ep.close()

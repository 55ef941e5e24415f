"""The hand-written demonstrator: six controllers run in order (approach, grasp, turn, reposition,
push, traverse), like the paper's hand-coded trajectory: PID on the arm joints, velocity
settings for the base. It may read the simulator's true poses (the door, the handle, the base).

Each control step the demonstrator returns a Command: the base's (speed, turn), the arm's motor
velocities (the PID output, which is what is logged and what the motor programs read) and the
PID targets. A segment ends when its goal is reached and it has lasted `min_segment_steps`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sas_pipe.constants import (
    ARM_JOINT_LIMITS_RAD,
    ARM_VELOCITY_LIMIT_RAD_S,
    GRIPPER_OPENING_LIMITS_M,
    GRIPPER_VELOCITY_LIMIT_M_S,
    SEGMENTS,
)
from sas_pipe.record.robot import (
    ARM_DOF,
    FOREARM_M,
    GRASP_FROM_WRIST_M,
    SHOULDER_IN_BASE_M,
    UPPER_ARM_M,
    Robot,
    wrap_angle,
)
from sas_pipe.record.world import HANDLE_UNLATCH_RAD, World

STOW_RAD = np.array([0.0, 1.25, -2.5, 0.0])   # arm folded up and back over the base
GRIPPER_OPEN_M = 0.07
GRASP_DEPTH_M = 0.075      # grasp point on the hub, out from the panel's face (hub is 0.10)
PREGRASP_BACK_M = 0.07     # the pre-grasp point is this much further back along the hub axis
PUSH_HEIGHT_M = 0.40       # the closed fingertips push the panel at this height
PUSH_GAP_M = 0.02          # fingertips this far from the panel when the push pose is reached
FINGERTIP_BEYOND_GRASP_M = 0.03
TURN_EXTRA_RAD = 0.03      # turn a little past pi/4 (the handle's stop is pi/4 + 0.05)
KP, KI, KD = 6.0, 1.5, 0.05
GRIPPER_KP = 4.0
JOINT_TRAJ_RATE = 0.55
MIN_TURN_RAD_S = 0.3     # fraction of each joint's velocity limit the planned motions use

MAX_SEGMENT_S = {"approach": 30.0, "grasp": 12.0, "turn": 10.0, "reposition": 12.0,
                 "push": 20.0, "traverse": 15.0}


@dataclass
class Command:
    """What the demonstrator sends in one control step."""

    segment: int
    speed_m_s: float
    turn_rad_s: float
    arm_rad_s: np.ndarray        # (4,) 3 arm joints + wrist, the velocities sent to the motors
    gripper_m_s: float           # finger opening rate sent
    arm_target_rad: np.ndarray   # (4,) the PID targets
    gripper_target_m: float      # the gripper PID's target opening


@dataclass
class ArmPID:
    """Per-joint PID from position error to a velocity command, clipped to the joint's limit."""

    dt: float
    integral: np.ndarray = field(default_factory=lambda: np.zeros(4))
    prev_error: np.ndarray | None = None
    limits: np.ndarray = field(default_factory=lambda: np.array(
        [ARM_VELOCITY_LIMIT_RAD_S[n] for n in ARM_DOF]))

    def __call__(self, target: np.ndarray, q: np.ndarray) -> np.ndarray:
        err = target - q
        d = np.zeros(4) if self.prev_error is None else (err - self.prev_error) / self.dt
        self.prev_error = err
        self.integral = np.clip(self.integral + err * self.dt, -0.2, 0.2)
        return np.clip(KP * err + KI * self.integral + KD * d, -self.limits, self.limits)


class Trajectory:
    """Min-jerk joint-space motion from `start` to `goal`, timed by the slowest joint."""

    def __init__(self, start: np.ndarray, goal: np.ndarray, t0: float, min_s: float = 0.5):
        self.start, self.goal, self.t0 = np.asarray(start, float), np.asarray(goal, float), t0
        lim = np.array([ARM_VELOCITY_LIMIT_RAD_S[n] for n in ARM_DOF]) * JOINT_TRAJ_RATE
        # peak speed of a min-jerk profile is 1.875 x the mean speed
        self.duration = max(min_s, float(np.max(np.abs(self.goal - self.start) * 1.875 / lim)))

    def __call__(self, t: float) -> np.ndarray:
        s = np.clip((t - self.t0) / self.duration, 0.0, 1.0)
        s = s ** 3 * (10 - 15 * s + 6 * s * s)
        return self.start + (self.goal - self.start) * s

    def done(self, t: float) -> bool:
        return t >= self.t0 + self.duration


def clip_arm(q: np.ndarray) -> np.ndarray:
    lo = np.array([ARM_JOINT_LIMITS_RAD[n][0] for n in ARM_DOF])
    hi = np.array([ARM_JOINT_LIMITS_RAD[n][1] for n in ARM_DOF])
    return np.clip(q, lo + 1e-3, hi - 1e-3)


class Demonstrator:
    """Runs the six segments; call `step(t)` once per control step, read `done`/`success`."""

    def __init__(self, robot: Robot, world: World, cfg):
        self.robot, self.world, self.cfg = robot, world, cfg
        self.dt = 1.0 / cfg.control_rate_hz
        self.pid = ArmPID(self.dt)
        self.segment = 0
        self.seg_steps = 0
        self.phase = 0
        self.phase_t0 = 0.0
        self.traj: Trajectory | None = None
        self.arm_target = STOW_RAD.copy()
        self.gripper_target = 0.0
        self.wrist_grasp = 0.0
        self.done = False
        self.success = False
        self.failure = ""
        self.boundaries: list[int] = [0]   # first step of each segment

    # --- geometry ---------------------------------------------------------------------------
    def ik(self, point: np.ndarray, wrist: float) -> np.ndarray:
        """Arm angles that put the grasp point (between the finger pads) at a world point.

        Shoulder yaw aims the arm's plane at the point; elbow-up planar two-link solution with the
        forearm + wrist + fingers as one link of FOREARM_M + GRASP_FROM_WRIST_M."""
        pos, rot = self.robot.link_matrix("base_link")
        local = rot.T @ (np.asarray(point) - pos) - np.array(SHOULDER_IN_BASE_M)
        q0 = math.atan2(local[1], local[0])
        r, z = math.hypot(local[0], local[1]), local[2]
        l1, l2 = UPPER_ARM_M, FOREARM_M + GRASP_FROM_WRIST_M
        c = np.clip((r * r + z * z - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
        q2 = -math.acos(c)
        q1 = math.atan2(z, r) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
        return clip_arm(np.array([q0, q1, q2, wrist]))

    def approach_goal(self) -> tuple[float, float]:
        """Base (x, y) from which the arm reaches the hub with its forearm level."""
        hub = self.world.handle_grasp_point(GRASP_DEPTH_M)
        base_z = self.robot.base_pose()[0][2]
        rise = hub[2] - (base_z + SHOULDER_IN_BASE_M[2])
        reach = math.sqrt(max(UPPER_ARM_M ** 2 - rise ** 2, 0.0)) + FOREARM_M + GRASP_FROM_WRIST_M
        return hub[0] - reach - SHOULDER_IN_BASE_M[0], hub[1]

    # --- helpers ----------------------------------------------------------------------------
    def _plan(self, goal: np.ndarray, t: float, min_s: float = 0.5) -> None:
        self.traj = Trajectory(self.arm_target, clip_arm(goal), t, min_s)

    def _line_follow(self, y_line: float, x_goal: float, v_max: float, k_lat: float = 2.0,
                     max_heading: float = 0.6) -> tuple[float, float]:
        """Drive along the line y = y_line towards +x, slowing to stop at x_goal."""
        pos, yaw = self.robot.base_pose()
        ex = x_goal - pos[0]
        heading = float(np.clip(-math.atan(k_lat * (pos[1] - y_line)), -max_heading, max_heading))
        herr = wrap_angle(heading - yaw)
        v = float(np.clip(1.2 * ex, -v_max, v_max))
        if abs(v) < 0.02 and abs(ex) > 0.004:
            v = math.copysign(0.02, ex)
        v *= max(0.0, math.cos(herr)) ** 2
        # skid steer scrubs: below ~0.3 rad/s a turn in place stalls on static friction
        w = 4.0 * herr
        if 0.01 < abs(herr) and abs(w) < MIN_TURN_RAD_S:
            w = math.copysign(MIN_TURN_RAD_S, herr)
        return v, w

    def _next_segment(self, step: int) -> None:
        self.segment += 1
        self.seg_steps = 0
        self.phase = 0
        self.boundaries.append(step)

    # --- the controllers --------------------------------------------------------------------
    def step(self, step: int) -> Command:
        """The command for control step `step` (t = step / control_rate_hz)."""
        t = step * self.dt
        speed, turn = 0.0, 0.0
        name = SEGMENTS[self.segment]
        if self.seg_steps * self.dt > MAX_SEGMENT_S[name]:
            self.done, self.failure = True, f"{name} did not finish in {MAX_SEGMENT_S[name]} s"
        goal_reached = False
        if name == "approach":
            speed, turn, goal_reached = self._approach()
        elif name == "grasp":
            goal_reached = self._grasp(t)
        elif name == "turn":
            goal_reached = self._turn(t)
        elif name == "reposition":
            goal_reached = self._reposition(t)
        elif name == "push":
            speed, turn, goal_reached = self._push()
        elif name == "traverse":
            speed, turn, goal_reached = self._traverse()
        if self.traj is not None:
            self.arm_target = self.traj(t)
        q = self.robot.arm_positions()
        arm_cmd = self.pid(self.arm_target, q)
        opening = self.robot.gripper_opening()
        grip_cmd = float(np.clip(GRIPPER_KP * (self.gripper_target - opening),
                                 -GRIPPER_VELOCITY_LIMIT_M_S, GRIPPER_VELOCITY_LIMIT_M_S))
        cmd = Command(self.segment, speed, turn, arm_cmd, grip_cmd, self.arm_target.copy(),
                      self.gripper_target)
        self.seg_steps += 1
        if goal_reached and self.seg_steps >= self.cfg.min_segment_steps and not self.done:
            if self.segment == len(SEGMENTS) - 1:
                self.done, self.success = True, self.check_success()
                if not self.success:
                    self.failure = "traverse ended without the robot through the open door"
            else:
                self._next_segment(step + 1)
        return cmd

    def _approach(self) -> tuple[float, float, bool]:
        x_goal, y_goal = self.approach_goal()
        pos, yaw = self.robot.base_pose()
        if self.phase == 0:          # drive onto the hub's line, facing the door
            speed, turn = self._line_follow(y_goal, x_goal, 0.3, k_lat=3.0)
            if abs(x_goal - pos[0]) < 0.01:
                self.phase = 1
            return speed, turn, False
        herr = wrap_angle(-yaw)
        if self.phase == 1:          # square up in place
            if abs(herr) < 0.012:
                self.phase = 2
                return 0.0, 0.0, False
            return 0.0, math.copysign(max(MIN_TURN_RAD_S, min(3.0 * abs(herr), 0.6)), herr), False
        # creep straight to the exact distance (turning in place shifts the base a little); the
        # arm's shoulder yaw takes up what lateral error is left
        ex = x_goal - pos[0]
        if abs(ex) < 0.004:
            return 0.0, 0.0, True
        if abs(herr) > 0.03:
            self.phase = 1
        speed = math.copysign(min(max(abs(ex), 0.02), 0.05), ex)
        return speed, 2.0 * herr, False

    def _grasp(self, t: float) -> bool:
        wrist = self.robot.arm_positions()[3]
        hub = self.world.handle_grasp_point(GRASP_DEPTH_M)
        pre = self.world.handle_grasp_point(GRASP_DEPTH_M + PREGRASP_BACK_M)
        if self.phase == 0:          # open and reach the pre-grasp point
            self.gripper_target = GRIPPER_OPEN_M
            self._plan(self.ik(pre, 0.0), t, 1.0)
            self.phase = 1
        elif self.phase == 1 and self.traj.done(t) and self._settled():
            self._plan(self.ik(hub, 0.0), t, 1.0)   # move in along the hub's axis
            self.phase = 2
        elif self.phase == 2 and self.traj.done(t) and self._settled():
            self.gripper_target = GRIPPER_OPENING_LIMITS_M[0]   # squeeze: the hub stops the fingers
            self.phase, self.phase_t0 = 3, t
        elif self.phase == 3:
            closed = self.robot.gripper_opening() < 0.036
            if closed and t - self.phase_t0 > 0.8:
                self.wrist_grasp = wrist
                return True
        return False

    def _turn(self, t: float) -> bool:
        if self.phase == 0:
            goal = self.arm_target.copy()
            goal[3] = self.wrist_grasp - (HANDLE_UNLATCH_RAD + TURN_EXTRA_RAD)
            # the handle's axis points into the room, the wrist's out of it: a negative wrist
            # roll turns the lever down (positive handle angle)
            self.traj = Trajectory(self.arm_target, goal, t, 2.2)
            self.phase = 1
        elif self.phase == 1 and not self.world.latched and self.traj.done(t):
            return True
        return False

    def _reposition(self, t: float) -> bool:
        if self.phase == 0:          # let go of the handle
            self.gripper_target = GRIPPER_OPEN_M
            self.phase, self.phase_t0 = 1, t
        elif self.phase == 1 and t - self.phase_t0 > 1.0:   # back off along the hub axis
            back = self.world.handle_grasp_point(GRASP_DEPTH_M + 0.10)
            self._plan(self.ik(back, self.arm_target[3]), t, 1.0)
            self.phase = 2
        elif self.phase == 2 and self.traj.done(t):          # to the push pose, fingers shut
            self.gripper_target = GRIPPER_OPENING_LIMITS_M[0]
            hub = self.world.handle_grasp_point(0.0)
            pos, _ = self.robot.base_pose()
            target = np.array([hub[0] - PUSH_GAP_M - FINGERTIP_BEYOND_GRASP_M,
                               pos[1], PUSH_HEIGHT_M])
            self._plan(self.ik(target, 0.0), t, 1.5)
            self.phase = 3
        elif self.phase == 3 and self.traj.done(t) and self._settled():
            return True
        return False

    def _push(self) -> tuple[float, float, bool]:
        lay = self.world.layout
        pos, _ = self.robot.base_pose()
        v, w = self._line_follow(lay.door_y_m, lay.wall_x_m + 2.0, 0.12, k_lat=1.5,
                                 max_heading=0.5)
        return v, w, self.world.door_angle() > 1.0 or pos[0] > lay.wall_x_m - 0.05

    def _traverse(self) -> tuple[float, float, bool]:
        lay = self.world.layout
        x_goal = lay.wall_x_m + 0.75
        v, w = self._line_follow(lay.door_y_m, x_goal + 0.3, 0.25, k_lat=2.0, max_heading=0.5)
        pos, _ = self.robot.base_pose()
        return v, w, pos[0] > x_goal

    def _settled(self, tol_rad: float = 0.02) -> bool:
        return bool(np.max(np.abs(self.arm_target - self.robot.arm_positions())) < tol_rad)

    def state_dict(self) -> dict:
        """The controller's internal state (JSON-ready), stored at every segment start."""
        traj = None if self.traj is None else {
            "start": self.traj.start.tolist(), "goal": self.traj.goal.tolist(),
            "t0": self.traj.t0, "duration": self.traj.duration}
        return {"segment": self.segment, "seg_steps": self.seg_steps, "phase": self.phase,
                "phase_t0": self.phase_t0, "arm_target": self.arm_target.tolist(),
                "gripper_target": self.gripper_target, "wrist_grasp": self.wrist_grasp,
                "pid_integral": self.pid.integral.tolist(),
                "pid_prev_error": None if self.pid.prev_error is None
                else self.pid.prev_error.tolist(),
                "trajectory": traj, "boundaries": list(self.boundaries)}

    def load_state_dict(self, state: dict) -> None:
        """Inverse of state_dict."""
        self.segment, self.seg_steps, self.phase = state["segment"], state["seg_steps"], \
            state["phase"]
        self.phase_t0 = state["phase_t0"]
        self.arm_target = np.array(state["arm_target"])
        self.gripper_target = state["gripper_target"]
        self.wrist_grasp = state["wrist_grasp"]
        self.pid.integral = np.array(state["pid_integral"])
        self.pid.prev_error = None if state["pid_prev_error"] is None \
            else np.array(state["pid_prev_error"])
        traj = state["trajectory"]
        self.traj = None
        if traj is not None:
            self.traj = Trajectory(np.array(traj["start"]), np.array(traj["goal"]), traj["t0"])
            self.traj.duration = traj["duration"]
        self.boundaries = list(state["boundaries"])

    def check_success(self) -> bool:
        """Door open and the whole base beyond the door wall."""
        pos, _ = self.robot.base_pose()
        return bool(self.world.door_angle() > 0.9
                    and pos[0] > self.world.layout.wall_x_m + 0.5)

    def segment_spans(self, last_step: int) -> list[tuple[str, int, int]]:
        """[(name, first_step, last_step)] of the segments entered so far."""
        ends = self.boundaries[1:] + [last_step + 1]
        return [(SEGMENTS[i], b, e - 1) for i, (b, e) in enumerate(zip(self.boundaries, ends))]

"""The hand-written demonstrator: six controllers run in order (approach, grasp, turn, reposition,
push, traverse), like the paper's hand-coded trajectory: "a sequence of PID controllers for the
arm" and velocity settings for the base. It may read the simulator's true poses (the door, the
handle, the base) for its set-points.

Every controller is state feedback: the arm's PID drives the joints to a set-point (from a
closed-form inverse kinematics of a point in the world), the base's speed and turn are functions
of its pose. Every phase change, and every segment end, is triggered by a sensed event (a
distance reached, the heading, touch, the beam across the fingers, the latch released, the door
angle), never by a clock or a settle wait; `transitions` records each with its trigger, and
sas_pipe/robot/spangle/task.py holds the conditions (shared with evaluate's goal tests).

Each control step the demonstrator returns a Command: the base's (speed, turn), the arm's motor
velocities (the PID output, which is what is logged and what the motor programs read) and the
PID set-points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sas_pipe.robot.spangle import task
from sas_pipe.robot.spangle.constants import (
    ARM_JOINT_LIMITS_RAD,
    ARM_VELOCITY_LIMIT_RAD_S,
    GRIPPER_OPENING_LIMITS_M,
    SEGMENTS,
)
from sas_pipe.robot.spangle.robot import (
    ARM_DOF,
    FOREARM_M,
    GRASP_FROM_WRIST_M,
    SHOULDER_IN_BASE_M,
    UPPER_ARM_M,
    Robot,
    gripper_rate,
    wrap_angle,
)
from sas_pipe.robot.spangle.sensors import ContactSensors
from sas_pipe.robot.spangle.world import HANDLE_UNLATCH_RAD, World

STOW_RAD = np.array([0.0, 1.25, -2.5, 0.0])   # arm folded up and back over the base
GRIPPER_OPEN_M = 0.07
GRASP_DEPTH_M = 0.085      # grasp point on the hub, out from the panel's face (hub is 0.10): the
# palm (0.03 behind the grasp point) stays 1.5 cm off the hub's end, the fingertips 1 cm off the lever
PREGRASP_BACK_M = 0.07     # the pre-grasp point is this much further back along the hub axis
BACKOFF_M = 0.10           # after letting go, back off this far along the hub axis
TURN_EXTRA_RAD = 0.15      # aim past pi/4: the fingers slip ~0.1 rad on the hub (the stop at pi/4 + 0.05 holds it)
KP, KI, KD = 6.0, 1.5, 0.05
MIN_TURN_RAD_S = 0.3       # skid steer: below ~0.3 rad/s a turn in place stalls on friction
# Fraction of each joint's velocity limit the PID may use, per arm phase: the PID's output
# vector is scaled down as a whole (its direction kept) when a joint would exceed it.
ARM_RATE = {"reach": 0.5, "insert": 0.25, "turn": 0.2, "backoff": 0.3, "to_panel": 0.4,
            "hold": 0.5}
ARRIVED_WRIST_RAD = 0.03   # the wrist back level before the push
# Distances (m) at which a reaching phase counts as arrived.
ARRIVED_M = {"pregrasp": 0.012, "hub": 0.01, "backoff": 0.02, "push_pose": 0.01}

# Segments that take longer than this fail (a stuck controller, not a phase timer).
MAX_SEGMENT_S = {"approach": 40.0, "grasp": 15.0, "turn": 10.0, "reposition": 15.0,
                 "push": 30.0, "traverse": 20.0}
# The controller each segment runs (the one SpangleConfig.command_noise_frac perturbs): the
# base's velocity settings or the arm's joint PID. Not the gripper: its set-point is not a
# velocity, and noise on its squeeze drops the handle. (In turn, arm noise of 5 % of the joints'
# velocity limits tore the grasp open in 3 of 4 seeds, `sas-pipe record RUN --demos 4 --config
# command_noise_frac=0.05`; at 2 %, with the turn rolling on while the latch holds, 10 of 10.)
DRIVES = {"approach": "base", "grasp": "arm", "turn": "arm", "reposition": "arm",
          "push": "base", "traverse": "base"}
# The sensed events a transition may be triggered by.
EVENTS = ("distance", "heading", "touch", "beam", "latch_released", "door_angle", "released")


# The controllers each segment runs, in the order they first run (a phase may be entered again:
# the approach squares up again after creeping). The logs name them within their segment
# ("grasp.insert"), and number them by their place in PHASES (the Segment message's
# phase_index): each is a sub-skill that `--segments phases` learns on its own.
SEGMENT_PHASES: dict[str, tuple[str, ...]] = {
    "approach": ("drive", "square", "creep"),
    "grasp": ("reach", "insert", "close"),
    "turn": ("turn",),
    "reposition": ("release", "backoff", "push_pose"),
    "push": ("push", "let_go"),
    "traverse": ("clear", "drive"),
}
PHASES: tuple[str, ...] = tuple(f"{s}.{p}" for s in SEGMENTS for p in SEGMENT_PHASES[s])


def phase_label(segment: int, phase: str) -> tuple[str, int]:
    """(the phase's name within its segment, its index in PHASES); ("", -1) for no phase (a
    policy's rollout, which runs no controller of the demonstrator)."""
    if not phase:
        return "", -1
    name = f"{SEGMENTS[segment]}.{phase}"
    return name, PHASES.index(name)


@dataclass
class Command:
    """What the demonstrator sends in one control step."""

    segment: int
    speed_m_s: float
    turn_rad_s: float
    arm_rad_s: np.ndarray        # (4,) 3 arm joints + wrist, the velocities sent to the motors
    gripper_m_s: float           # finger opening rate sent
    arm_target_rad: np.ndarray   # (4,) the PID set-points
    gripper_target_m: float      # the gripper controller's set-point (opening)
    phase: str = ""              # the controller phase in force (SEGMENT_PHASES); "": none


@dataclass
class Transition:
    """One phase (or segment) change: at control step `step`, in `segment`, from phase `before`
    to `after` (after = "end" ends the segment), because of `event` (one of EVENTS)."""

    step: int
    segment: str
    before: str
    after: str
    event: str
    detail: str

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class ArmPID:
    """Per-joint PID from position error to a velocity command. The command vector is scaled
    as a whole to stay within `rate` x each joint's velocity limit, so the joints arrive
    together (a straight line in joint space) instead of the fastest first."""

    dt: float
    integral: np.ndarray = field(default_factory=lambda: np.zeros(4))
    prev_error: np.ndarray | None = None
    limits: np.ndarray = field(default_factory=lambda: np.array(
        [ARM_VELOCITY_LIMIT_RAD_S[n] for n in ARM_DOF]))

    def __call__(self, target: np.ndarray, q: np.ndarray, rate: float = 1.0) -> np.ndarray:
        err = target - q
        d = np.zeros(4) if self.prev_error is None else (err - self.prev_error) / self.dt
        self.prev_error = err
        self.integral = np.clip(self.integral + err * self.dt, -0.2, 0.2)
        u = KP * err + KI * self.integral + KD * d
        over = float(np.max(np.abs(u) / (rate * self.limits)))
        return u / over if over > 1.0 else u


def clip_arm(q: np.ndarray) -> np.ndarray:
    lo = np.array([ARM_JOINT_LIMITS_RAD[n][0] for n in ARM_DOF])
    hi = np.array([ARM_JOINT_LIMITS_RAD[n][1] for n in ARM_DOF])
    return np.clip(q, lo + 1e-3, hi - 1e-3)


def ik_in_base(p_base: np.ndarray, wrist: float, tool_m: float = GRASP_FROM_WRIST_M
               ) -> np.ndarray:
    """Demonstrator.ik for a point already in base_link's frame: the arm angles that put the
    tool point there, clipped (`clip_arm`). Needs no simulator: a program or a study that
    knows the point from the robot's own sensors can run it."""
    local = np.asarray(p_base) - np.array(SHOULDER_IN_BASE_M)
    q0 = math.atan2(local[1], local[0])
    r, z = math.hypot(local[0], local[1]), local[2]
    l1, l2 = UPPER_ARM_M, FOREARM_M + tool_m
    c = np.clip((r * r + z * z - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
    q2 = -math.acos(c)
    q1 = math.atan2(z, r) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    return clip_arm(np.array([q0, q1, q2, wrist]))


class Demonstrator:
    """Runs the six segments; call `step(step)` once per control step, read `done`/`success`."""

    def __init__(self, robot: Robot, world: World, cfg):
        self.robot, self.world, self.cfg = robot, world, cfg
        self.dt = 1.0 / cfg.control_rate_hz
        self.pid = ArmPID(self.dt)
        self.sensors = ContactSensors(robot.p, robot)   # touch and beam (noise-free)
        self.segment = 0
        self.seg_steps = 0
        self.phase = "drive"
        self.arm_target = STOW_RAD.copy()
        self.arm_rate = ARM_RATE["hold"]
        self.gripper_target = 0.0
        self.wrist_grasp = 0.0
        self.turn_extra = TURN_EXTRA_RAD   # how far past pi/4 the turn aims the wrist
        self.done = False
        self.success = False
        self.failure = ""
        self.boundaries: list[int] = [0]   # first step of each segment
        self.transitions: list[Transition] = []
        self.held_steps = 0   # steps a reached goal waited for min_segment_steps (should be 0)
        self._step = 0

    # --- geometry ---------------------------------------------------------------------------
    def ik(self, point: np.ndarray, wrist: float, tool_m: float = GRASP_FROM_WRIST_M) -> np.ndarray:
        """Arm angles that put the tool point (`tool_m` out from the wrist roll joint along the
        fingers: the grasp point by default) at a world point.

        Shoulder yaw aims the arm's plane at the point; elbow-up planar two-link solution with the
        forearm + wrist + fingers as one link of FOREARM_M + tool_m (`ik_in_base`)."""
        pos, rot = self.robot.link_matrix("base_link")
        return ik_in_base(rot.T @ (np.asarray(point) - pos), wrist, tool_m)

    def approach_goal(self) -> tuple[float, float]:
        """Base (x, y) from which the arm reaches the hub with its forearm level."""
        hub = self.world.handle_grasp_point(GRASP_DEPTH_M)
        base_z = self.robot.link_frame("base_link")[0][2]   # (base_pose's, without its yaw)
        rise = hub[2] - (base_z + SHOULDER_IN_BASE_M[2])
        reach = math.sqrt(max(UPPER_ARM_M ** 2 - rise ** 2, 0.0)) + FOREARM_M + GRASP_FROM_WRIST_M
        return hub[0] - reach - SHOULDER_IN_BASE_M[0], hub[1]

    # --- helpers ----------------------------------------------------------------------------
    def _to(self, phase: str, event: str, detail: str = "") -> None:
        """Change phase because of a sensed `event`."""
        assert event in EVENTS, event
        assert phase == "end" or phase in SEGMENT_PHASES[SEGMENTS[self.segment]], phase
        self.transitions.append(Transition(self._step, SEGMENTS[self.segment], self.phase, phase,
                                           event, detail))
        self.phase = phase

    def _aim(self, q: np.ndarray, phase_rate: str) -> None:
        self.arm_target = clip_arm(q)
        self.arm_rate = ARM_RATE[phase_rate]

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
        w = 4.0 * herr
        if 0.01 < abs(herr) and abs(w) < MIN_TURN_RAD_S:
            w = math.copysign(MIN_TURN_RAD_S, herr)
        return v, w

    def _first_phase(self) -> str:
        return {"approach": "drive", "grasp": "reach", "turn": "turn", "reposition": "release",
                "push": "push", "traverse": "clear"}[SEGMENTS[self.segment]]

    # --- the controllers --------------------------------------------------------------------
    def step(self, step: int) -> Command:
        """The command for control step `step` (t = step / control_rate_hz)."""
        self._step = step
        speed, turn = 0.0, 0.0
        name = SEGMENTS[self.segment]
        if self.seg_steps * self.dt > MAX_SEGMENT_S[name]:
            self.done, self.failure = True, f"{name} did not finish in {MAX_SEGMENT_S[name]} s"
        end: tuple[str, str] | None = None     # (event, detail) once the segment's goal holds
        if name == "approach":
            speed, turn, end = self._approach()
        elif name == "grasp":
            end = self._grasp()
        elif name == "turn":
            end = self._turn()
        elif name == "reposition":
            end = self._reposition()
        elif name == "push":
            speed, turn, end = self._push()
        elif name == "traverse":
            speed, turn, end = self._traverse()
        q = self.robot.arm_positions()
        arm_cmd = self.pid(self.arm_target, q, self.arm_rate)
        opening = self.robot.gripper_opening()
        grip_cmd = gripper_rate(self.gripper_target, opening)
        cmd = Command(self.segment, speed, turn, arm_cmd, grip_cmd, self.arm_target.copy(),
                      self.gripper_target, self.phase)
        self.seg_steps += 1
        if end is not None and not self.done:
            if self.seg_steps < self.cfg.min_segment_steps:
                self.held_steps += 1      # the contract's minimum length, not a wait we want
            elif self.segment == len(SEGMENTS) - 1:
                self._to("end", *end)
                self.done, self.success = True, self.check_success()
                if not self.success:
                    self.failure = "traverse ended without the robot through the open door"
            else:
                self._to("end", *end)
                self.segment += 1
                self.seg_steps = 0
                self.phase = self._first_phase()
                self.boundaries.append(step + 1)
        return cmd

    def _approach(self):
        x_goal, y_goal = self.approach_goal()
        pos, yaw = self.robot.base_pose()
        herr = wrap_angle(-yaw)
        if self.phase == "drive":          # drive onto the hub's line, facing the door
            speed, turn = self._line_follow(y_goal, x_goal, 0.3, k_lat=3.0)
            if abs(x_goal - pos[0]) < 0.01:
                self._to("square", "distance", f"{x_goal - pos[0]:+.4f} m to the approach x")
                return 0.0, 0.0, None
            return speed, turn, None
        if self.phase == "square":         # square up in place
            if abs(herr) < 0.012:
                self._to("creep", "heading", f"{herr:+.4f} rad off the door normal")
                return 0.0, 0.0, None
            return 0.0, math.copysign(max(MIN_TURN_RAD_S, min(3.0 * abs(herr), 0.6)), herr), None
        # creep straight to the exact distance (turning in place shifts the base a little); the
        # arm's shoulder yaw takes up what lateral error is left
        ex = x_goal - pos[0]
        if task.approach_reached(pos[0], yaw, x_goal):
            return 0.0, 0.0, ("distance", f"{ex:+.4f} m to the approach x")
        if abs(herr) > 0.03:
            self._to("square", "heading", f"{herr:+.4f} rad off the door normal")
        return math.copysign(min(max(abs(ex), 0.02), 0.05), ex), 2.0 * herr, None

    def _grasp(self):
        hub = self.world.handle_grasp_point(GRASP_DEPTH_M)
        gp = task.grasp_point(self.robot)
        if self.phase == "reach":      # open, and reach the pre-grasp point in front of the hub
            self.gripper_target = GRIPPER_OPEN_M
            pre = self.world.handle_grasp_point(GRASP_DEPTH_M + PREGRASP_BACK_M)
            self._aim(self.ik(pre, 0.0), "reach")
            d = float(np.linalg.norm(gp - pre))
            if d < ARRIVED_M["pregrasp"] and self.robot.gripper_opening() > GRIPPER_OPEN_M - 0.005:
                self._to("insert", "distance", f"grasp point {d:.4f} m from the pre-grasp point")
        elif self.phase == "insert":   # move in along the hub's axis
            self._aim(self.ik(hub, 0.0), "insert")
            d = float(np.linalg.norm(gp - hub))
            if d < ARRIVED_M["hub"] and self.sensors.beam():
                self._to("close", "beam", f"beam broken, grasp point {d:.4f} m from the hub")
        elif self.phase == "close":    # squeeze: the hub stops the fingers
            self.gripper_target = GRIPPER_OPENING_LIMITS_M[0]
            r = self.sensors.read()
            if task.grasped(self.robot.gripper_opening(), r.gripper_beam, task.pads_touching(r)):
                self.wrist_grasp = float(self.robot.arm_positions()[3])
                return ("touch", f"closed to {self.robot.gripper_opening():.4f} m, beam broken")
        return None

    def _turn(self):
        # roll the wrist down past pi/4 while the fingers squeeze; the handle's axis points into
        # the room, the wrist's out of it: a negative wrist roll turns the lever down
        if not self.world.latched:
            return ("latch_released", f"handle at {self.world.handle_angle():.3f} rad")
        wrist = float(self.robot.arm_positions()[3])
        if abs(wrist - self.arm_target[3]) < ARRIVED_WRIST_RAD and self.seg_steps > 1:
            # the wrist is at its set-point and the latch still holds: the fingers slipped more
            # than TURN_EXTRA_RAD on the hub (a grasp a little off the hub's axis), roll on
            self.turn_extra += TURN_EXTRA_RAD
            self._to("turn", "distance", f"wrist at {wrist:+.3f}, handle at "
                     f"{self.world.handle_angle():.3f} rad, still latched")
        goal = self.arm_target.copy()
        goal[3] = self.wrist_grasp - (HANDLE_UNLATCH_RAD + self.turn_extra)
        self._aim(goal, "turn")
        return None

    def _reposition(self):
        if self.phase == "release":    # let go of the handle
            self.gripper_target = GRIPPER_OPEN_M
            r = self.sensors.read()
            # (the beam stays broken: the hub is still between the open fingers)
            if self.robot.gripper_opening() > GRIPPER_OPEN_M - 0.01 and not r.gripper_touch:
                self._to("backoff", "released", "fingers open, no pad touching")
        elif self.phase == "backoff":  # back off along the hub's axis
            back = self.world.handle_grasp_point(GRASP_DEPTH_M + BACKOFF_M)
            self._aim(self.ik(back, self.arm_target[3]), "backoff")
            d = float(np.linalg.norm(task.grasp_point(self.robot) - back))
            if d < ARRIVED_M["backoff"]:
                self._to("push_pose", "distance", f"grasp point {d:.4f} m from the back-off point")
        elif self.phase == "push_pose":  # fingers shut, fingertips to the push pose
            self.gripper_target = GRIPPER_OPENING_LIMITS_M[0]
            pose = self.push_pose_point()
            self._aim(self.ik(pose, 0.0, task.FINGERTIP_FROM_WRIST_M), "to_panel")
            tips = task.fingertip_point(self.robot)
            d = float(np.linalg.norm(tips - pose))
            wrist = float(self.robot.arm_positions()[3])   # the fingers level (the tips don't show it)
            if d < ARRIVED_M["push_pose"] and abs(wrist) < ARRIVED_WRIST_RAD and task.push_ready(
                    self.world.layout, task.in_base_frame(self.robot, tips),
                    self.robot.gripper_opening()):
                return ("distance", f"fingertips {d:.4f} m from the push pose, wrist {wrist:+.3f}")
        return None

    def push_pose_point(self) -> np.ndarray:
        """World point of the fingertips' push pose: PUSH_FORWARD_M ahead of base_link,
        push_min_left + PUSH_LEFT_MARGIN_M to its left, at push height."""
        pos, rot = self.robot.link_matrix("base_link")
        left = task.push_min_left(self.world.layout) + task.PUSH_LEFT_MARGIN_M
        p = pos + rot @ np.array([task.PUSH_FORWARD_M, left, 0.0])
        return np.array([p[0], p[1], task.PUSH_HEIGHT_M])

    def _push(self):
        """The arm holds its pose (the PID keeps reposition's last set-point); the base drives
        straight along the traverse line, and the fingertips open the door as it goes. At the
        pass angle the base turns in place, clockwise, until the fingertips are below the free
        edge: it has let go of the door, and nothing of the robot touches it from then on."""
        lay = self.world.layout
        angle = self.world.door_angle()
        tips = task.fingertip_point(self.robot)
        self.arm_rate = ARM_RATE["hold"]
        if self.phase == "push":
            # SpangleConfig.push_past_rad: where the demonstrator lets go, at or past the pass
            # angle (a margin for a policy fitted to its pushes; the goal test is unchanged)
            # (push_past_rad >= 0, so at the target the door is passable)
            target = task.pass_angle(lay) + self.cfg.push_past_rad
            if angle >= target:
                self._to("let_go", "door_angle",
                         f"door {angle:.3f} rad >= pass angle {task.pass_angle(lay):.3f}"
                         + (f" + {self.cfg.push_past_rad:g}" if self.cfg.push_past_rad else ""))
                return 0.0, 0.0, None
            # slow down near the target, so the base stops there and the door stays
            v_max = float(np.clip(1.5 * (target + 0.03 - angle), 0.03, 0.15))
            y_line = task.traverse_line_y(lay)
            v, w = self._line_follow(y_line, lay.wall_x_m + 1.5, v_max, k_lat=1.5,
                                     max_heading=0.2)
            return v, w, None
        if task.push_done(lay, angle, tips):
            y_edge = task.free_edge_y(lay, angle)
            below = y_edge - tips[1]
            return 0.0, 0.0, ("distance", f"fingertips {below:.3f} m below the free edge")
        return 0.0, -MIN_TURN_RAD_S, None

    def _traverse(self):
        """Drive straight on until the fingertips are past the panel's free edge (turning back
        onto the line before would swing them into it), then along the traverse line."""
        lay = self.world.layout
        self.arm_rate = ARM_RATE["hold"]
        if self.phase == "clear":
            if task.past_free_edge(lay, self.world.door_angle(), task.fingertip_point(self.robot)):
                self._to("drive", "distance", "fingertips past the free edge")
            return 0.15, 0.0, None
        y_line = task.traverse_line_y(lay)
        x_goal = lay.wall_x_m + task.TRAVERSE_PAST_M
        v, w = self._line_follow(y_line, x_goal + 0.3, 0.2, k_lat=2.0, max_heading=0.3)
        pos, _ = self.robot.base_pose()
        if task.traversed(lay, pos[0]):
            return 0.0, 0.0, ("distance", f"base {pos[0] - lay.wall_x_m:.3f} m past the wall")
        return v, w, None

    def state_dict(self) -> dict:
        """The controller's internal state (JSON-ready), stored at every segment start."""
        return {"segment": self.segment, "seg_steps": self.seg_steps, "phase": self.phase,
                "arm_target": self.arm_target.tolist(), "arm_rate": self.arm_rate,
                "gripper_target": self.gripper_target, "wrist_grasp": self.wrist_grasp,
                "turn_extra": self.turn_extra,
                "pid_integral": self.pid.integral.tolist(),
                "pid_prev_error": None if self.pid.prev_error is None
                else self.pid.prev_error.tolist(),
                "boundaries": list(self.boundaries),
                "transitions": [t.as_dict() for t in self.transitions],
                "held_steps": self.held_steps}

    def load_state_dict(self, state: dict) -> None:
        """Inverse of state_dict."""
        self.segment, self.seg_steps, self.phase = state["segment"], state["seg_steps"], \
            state["phase"]
        self.arm_target = np.array(state["arm_target"])
        self.arm_rate = state["arm_rate"]
        self.gripper_target = state["gripper_target"]
        self.wrist_grasp = state["wrist_grasp"]
        # logs from before the turn rolled on when the latch held have no turn_extra
        self.turn_extra = state.get("turn_extra", TURN_EXTRA_RAD)
        self.pid.integral = np.array(state["pid_integral"])
        self.pid.prev_error = None if state["pid_prev_error"] is None \
            else np.array(state["pid_prev_error"])
        self.boundaries = list(state["boundaries"])
        self.transitions = [Transition(**t) for t in state["transitions"]]
        self.held_steps = state["held_steps"]

    def check_success(self) -> bool:
        """Door open and the whole base beyond the door wall."""
        pos, _ = self.robot.base_pose()
        return task.through_the_door(self.world.layout, pos[0], self.world.door_angle())

    def segment_spans(self, last_step: int) -> list[tuple[str, int, int]]:
        """[(name, first_step, last_step)] of the segments entered so far."""
        ends = self.boundaries[1:] + [last_step + 1]
        return [(SEGMENTS[i], b, e - 1) for i, (b, e) in enumerate(zip(self.boundaries, ends))]

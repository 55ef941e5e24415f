"""The handoff test: does the next skill's own controller succeed from where a skill left off?

Beside a skill's goal test, which judges the state a rollout ends in against the demonstrator's
stopping rule, the handoff test asks what the goal is for: from the rollout's end state, the
demonstrator's controller of the next segment runs (state feedback only: its set-points come
from the simulator's true poses and the robot's touch and beam sensors, nothing from the log or
the demonstration), within the demonstrator's own budget for it (`MAX_SEGMENT_S`), and the
handoff holds if that controller reaches its segment's goal test. The no-policy control runs the
same controller from the skill's own saved start state: where it succeeds too, the skill's
policy was not needed for the handoff.

The controller is entered as the demonstrator enters a segment, with what it would carry over
taken from the state instead: its first phase, a fresh PID, the arm's set-point where the arm is
(held), the wrist angle at the grasp where the wrist is, and the gripper set-point shut (what the
demonstrator holds entering every segment whose controller does not set it itself).
"""

from __future__ import annotations

import math
import os
import tempfile

from sas_pipe.closedloop.startstate import DemoLog, restore_segment_start
from sas_pipe.robot.spangle.constants import GRIPPER_OPENING_LIMITS_M, SEGMENTS
from sas_pipe.robot.spangle.demonstrator import (
    ARM_RATE,
    MAX_SEGMENT_S,
    SEGMENT_PHASES,
    TURN_EXTRA_RAD,
    ArmPID,
)
from sas_pipe.robot.spangle.episode import Episode
from sas_pipe.robot.spangle.goals import GoalTest


def next_segment(segment: str) -> str | None:
    """The segment after `segment` in the task; None after the last."""
    i = SEGMENTS.index(segment)
    return SEGMENTS[i + 1] if i + 1 < len(SEGMENTS) else None


def save_state(ep: Episode, step: int) -> tuple[bytes, dict]:
    """The simulator's full state (PyBullet `saveBullet`) and the episode's snapshot at `step`:
    what `Episode.restore` takes. Reads `ep` only."""
    fd, tmp = tempfile.mkstemp(suffix=".bullet")
    os.close(fd)
    try:
        ep.p.saveBullet(tmp)
        with open(tmp, "rb") as f:
            bullet = f.read()
    finally:
        os.unlink(tmp)
    return bullet, ep.snapshot(step)


def restore_state(log: DemoLog, bullet: bytes, snapshot: dict) -> Episode:
    """A new Episode of the log's seed in the saved state (the caller closes it)."""
    ep = Episode(log.seed, log.record_config())
    try:
        ep.restore(bullet, snapshot, controller=False)
    except BaseException:
        ep.close()
        raise
    return ep


def enter_controller(ep: Episode, segment: str) -> None:
    """Make `ep`'s demonstrator run `segment`'s controller from the state `ep` is in (see the
    module docstring)."""
    demo = ep.demo
    q = ep.robot.arm_positions()
    demo.segment = SEGMENTS.index(segment)
    demo.seg_steps = 0
    demo.phase = SEGMENT_PHASES[segment][0]
    demo.done, demo.success, demo.failure = False, False, ""
    demo.pid = ArmPID(demo.dt)
    demo.arm_target = q.copy()
    demo.arm_rate = ARM_RATE["hold"]
    demo.gripper_target = GRIPPER_OPENING_LIMITS_M[0]
    demo.wrist_grasp = float(q[3])
    demo.turn_extra = TURN_EXTRA_RAD


def controller_reaches(ep: Episode, segment: str, step: int) -> tuple[bool, int]:
    """Run the demonstrator's controller of `segment` from `ep`'s state (control step `step`)
    until the segment's goal test holds, or for at most its budget (MAX_SEGMENT_S); no command
    noise. Returns (reached, steps run)."""
    enter_controller(ep, segment)
    goal = GoalTest(segment)
    budget = math.ceil(MAX_SEGMENT_S[segment] * ep.cfg.control_rate_hz)
    index = SEGMENTS.index(segment)
    for i in range(budget):
        if goal.reached(ep):
            return True, i
        cmd = ep.demo.step(step + i)
        ep.robot.command_base(cmd.speed_m_s, cmd.turn_rad_s)
        ep.robot.command_arm(cmd.arm_rad_s, cmd.gripper_m_s)
        ep.physics(ep.cfg.substeps)
        if ep.demo.segment != index or ep.demo.done:   # it ended (or gave up on) the segment
            return goal.reached(ep), i + 1
    return False, budget


def handoff_from(log: DemoLog, segment: str, bullet: bytes, snapshot: dict) -> bool:
    """The handoff of `segment` from a saved end state: the next segment's controller reaches
    its goal from there. The last segment has no next one: ValueError."""
    nxt = next_segment(segment)
    if nxt is None:
        raise ValueError(f"{segment!r} is the last segment: its handoff is its goal test")
    ep = restore_state(log, bullet, snapshot)
    try:
        return controller_reaches(ep, nxt, int(snapshot["step"]))[0]
    finally:
        ep.close()


def handoff_control(log: DemoLog, segment: str) -> bool | None:
    """The control: the next segment's controller from `segment`'s own saved start state, no
    policy run. None for the last segment."""
    nxt = next_segment(segment)
    if nxt is None:
        return None
    ep = restore_segment_start(log, segment)
    try:
        return controller_reaches(ep, nxt, log.spans[segment].first_step)[0]
    finally:
        ep.close()


class EndState:
    """A rollout observer (`rollout(..., observer=)`) that keeps the state the rollout ends in:
    the first state where `segment`'s goal holds (the rollout stops there), else the state
    after its last step (`max_steps`). `state`: (bullet bytes, snapshot), or None before."""

    def __init__(self, segment: str, first_step: int, max_steps: int):
        self.goal, self.first_step, self.max_steps = GoalTest(segment), first_step, max_steps
        self.state: tuple[bytes, dict] | None = None

    def __call__(self, i: int, ep: Episode) -> None:
        if self.state is None and (i >= self.max_steps or self.goal.reached(ep)):
            self.state = save_state(ep, self.first_step + i)

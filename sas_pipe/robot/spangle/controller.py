"""Spangle's own controllers run from any state: the handoff test's next skill (evaluate
--handoff, sas_pipe/closedloop/handoff.py), and the state a rollout ends in saved and restored.

The controller is entered as the demonstrator enters a segment, with what it would carry over
taken from the state instead: its first phase, a fresh PID, the arm's set-point where the arm is
(held), the wrist angle at the grasp where the wrist is, and the gripper set-point shut (what the
demonstrator holds entering every segment whose controller does not set it itself).
"""

from __future__ import annotations

import math

from sas_pipe.robot.bullet_state import save_bullet
from sas_pipe.robot.spangle.config import SpangleConfig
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


def save_state(ep: Episode, step: int) -> tuple[bytes, dict]:
    """The simulator's full state (PyBullet `saveBullet`) and the episode's snapshot at `step`:
    what `Episode.restore` takes. Reads `ep` only."""
    return save_bullet(ep.p), ep.snapshot(step)


def restore_state(seed: int, cfg: SpangleConfig, bullet: bytes, snapshot: dict) -> Episode:
    """A new Episode of `seed` in the saved state (the caller closes it)."""
    ep = Episode(seed, cfg, rays_skip_robot=True)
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

"""The handoff test: does the next skill's own controller succeed from where a skill left off?

Beside a skill's goal test, which judges the state a rollout ends in against the demonstrator's
stopping rule, the handoff test asks what the goal is for: from the rollout's end state, the
demonstrator's controller of the next segment runs (state feedback only: its set-points come
from the simulator's true poses and the robot's touch and beam sensors, nothing from the log or
the demonstration), within the demonstrator's own budget for it, and the handoff holds if that
controller reaches its segment's goal test. The controller, and saving and restoring a state,
are the log's robot's (`Robot.controller_reaches`, `save_state`, `restore_state`; Spangle's:
sas_pipe/robot/spangle/controller.py). The no-policy control runs the
same controller from the skill's own saved start state: where it succeeds too, the skill's
policy was not needed for the handoff.
"""

from __future__ import annotations

from collections.abc import Sequence

from sas_pipe.closedloop.startstate import DemoLog, restore_segment_start
from sas_pipe.robot.interface import Episode, GoalTest, Robot
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS


def next_segment(segment: str, skills: Sequence[str] | None = None) -> str | None:
    """The segment after `segment` in the task (`skills`, the robot's; default the default
    robot's); None after the last."""
    skills = list(skills if skills is not None else ROBOTS[DEFAULT_ROBOT].skills)
    i = skills.index(segment)
    return skills[i + 1] if i + 1 < len(skills) else None


def save_state(ep: Episode, step: int, robot: Robot | None = None) -> tuple[bytes, dict]:
    """The simulator's full state and the episode's snapshot at `step` (the robot's
    `save_state`; default the default robot). Reads `ep` only."""
    return (robot or ROBOTS[DEFAULT_ROBOT]).save_state(ep, step)


def restore_state(log: DemoLog, bullet: bytes, snapshot: dict) -> Episode:
    """A new Episode of the log's seed in the saved state (the caller closes it)."""
    return log.robot.restore_state(log.seed, log.record_config(), bullet, snapshot)


def controller_reaches(ep: Episode, segment: str, step: int,
                       robot: Robot | None = None) -> tuple[bool, int]:
    """Run the robot's own controller of `segment` from `ep`'s state (control step `step`)
    until the segment's goal test holds, or for at most its budget; no command noise.
    Returns (reached, steps run)."""
    return (robot or ROBOTS[DEFAULT_ROBOT]).controller_reaches(ep, segment, step)


def handoff_from(log: DemoLog, segment: str, bullet: bytes, snapshot: dict) -> bool:
    """The handoff of `segment` from a saved end state: the next segment's controller reaches
    its goal from there. The last segment has no next one: ValueError."""
    nxt = next_segment(segment, log.robot.skills)
    if nxt is None:
        raise ValueError(f"{segment!r} is the last segment: its handoff is its goal test")
    ep = restore_state(log, bullet, snapshot)
    try:
        return log.robot.controller_reaches(ep, nxt, int(snapshot["step"]))[0]
    finally:
        ep.close()


def handoff_control(log: DemoLog, segment: str) -> bool | None:
    """The control: the next segment's controller from `segment`'s own saved start state, no
    policy run. None for the last segment."""
    nxt = next_segment(segment, log.robot.skills)
    if nxt is None:
        return None
    ep = restore_segment_start(log, segment)
    try:
        return log.robot.controller_reaches(ep, nxt, log.spans[segment].first_step)[0]
    finally:
        ep.close()


class EndState:
    """A rollout observer (`rollout(..., observer=)`) that keeps the state the rollout ends in:
    the first state where `segment`'s goal (`goal`, default the robot's) holds (the rollout stops there), else the state
    after its last step (`max_steps`). `state`: (bullet bytes, snapshot), or None before."""

    def __init__(self, segment: str, first_step: int, max_steps: int,
                 robot: Robot | None = None, goal: GoalTest | None = None):
        self.robot = robot or ROBOTS[DEFAULT_ROBOT]
        self.goal, self.first_step, self.max_steps = (goal or self.robot.goal(segment),
                                                      first_step, max_steps)
        self.state: tuple[bytes, dict] | None = None

    def __call__(self, i: int, ep: Episode) -> None:
        if self.state is None and (i >= self.max_steps or self.goal.reached(ep)):
            self.state = self.robot.save_state(ep, self.first_step + i)

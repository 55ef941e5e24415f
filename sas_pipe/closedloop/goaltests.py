"""Goal tests derived from where the demonstrations end each skill (evaluate --goal-test derived).

The demonstrator's own stopping rule is what its controller waits for, not what the next skill
needs, and it can ask for more than the robot can see (the approach's 4 mm along the door
normal) or less than the next skill needs (it never tests the approach's offset from the hub's
line). A derived test instead asks for the state the demonstrations end the skill in, with the
tolerance their spread gives:

- the end state of skill k in a training demonstration is its saved start state of skill k+1
  (the recorder saves the simulator at every skill's first step: the step after skill k's
  last); the robot splits the skill's goal into quantities and events (`Robot.goal_state`);
- per quantity: centre c = the median of the demonstrations' end values, spread = the
  `quantile` of their absolute deviations from c, tolerance = max(spread, the robot's floor
  for it, `Robot.goal_floors`); the test holds when every quantity is within its tolerance of
  its centre and the events hold (the events: the demonstrator's own conditions that are not a
  tolerance, e.g. a grasp closed on the handle);
- a skill without quantities (its goal an event) keeps its events alone, which are the
  demonstrator's test; a skill no demonstration has an end state of (the last skill: no saved
  state after it; logs without saved states) keeps the robot's own test.

The demonstrator itself is unchanged: the recordings are as they were.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from sas_pipe.closedloop.startstate import DemoLog, restore_segment_start
from sas_pipe.robot.interface import GoalTest, Robot

GOAL_RULES = ("derived", "demonstrator")


@dataclass(frozen=True)
class Band:
    """One goal quantity's derived band: |value - centre| <= tol."""

    name: str
    centre: float
    tol: float
    spread: float       # the quantile of the demonstrations' |end - centre|
    floor: float        # the robot's least tolerance for it
    lo: float           # the demonstrations' smallest and largest end values
    hi: float


@dataclass(frozen=True)
class GoalSpec:
    """A skill's derived goal test: its bands (none: its events alone), from `n` ends."""

    skill: str
    bands: tuple[Band, ...]
    n: int
    events_held: int    # of the n demonstration ends, how many had the events holding

    def test(self, robot: Robot) -> GoalTest:
        """The derived test; the robot's own (the demonstrator's rule) where no demonstration
        had an end state of the skill (the last skill; logs without saved states), so that a
        skill whose quantities were never seen is not judged by its events alone."""
        return DerivedGoal(robot, self) if self.n else robot.goal(self.skill)

    def to_dict(self) -> dict:
        return {"skill": self.skill, "n": self.n, "events_held": self.events_held,
                "bands": [b.__dict__ for b in self.bands]}

    @classmethod
    def from_dict(cls, d: Mapping) -> GoalSpec:
        return cls(str(d["skill"]), tuple(Band(**b) for b in d["bands"]), int(d["n"]),
                   int(d["events_held"]))

    def digest_part(self) -> str:
        """What a stored rollout judged by this test depends on."""
        return json.dumps(self.to_dict(), sort_keys=True)


class DerivedGoal:
    """The GoalTest of a GoalSpec (`reached`, `residual`) on the robot's `goal_state`."""

    def __init__(self, robot: Robot, spec: GoalSpec):
        self.robot, self.spec = robot, spec

    def _state(self, ep) -> tuple[list[float], bool]:
        q, events = self.robot.goal_state(self.spec.skill, ep)
        return [max(0.0, abs(q[b.name] - b.centre) - b.tol) for b in self.spec.bands], events

    def reached(self, ep) -> bool:
        out, events = self._state(ep)
        return bool(events and not any(out))

    def residual(self, ep) -> float:
        """The quantities' distances outside their bands, summed, plus 1 if the events do not
        hold (0 when reached)."""
        out, events = self._state(ep)
        return float(sum(out) + (0.0 if events else 1.0))


def end_values(log: DemoLog, skills: Sequence[str]) -> dict[str, tuple[dict[str, float], bool]]:
    """skill -> the robot's goal_state of it in the state the demonstration ended it in (its
    saved start state of the next skill), for every skill of `skills` but the last that has
    one."""
    robot = log.robot
    out = {}
    for skill, nxt in itertools.pairwise(skills):
        if nxt not in log.states:
            continue
        ep = restore_segment_start(log, nxt)
        try:
            out[skill] = robot.goal_state(skill, ep)
        finally:
            ep.close()
    return out


def derive(robot: Robot, ends: Sequence[Mapping[str, tuple[dict[str, float], bool]]],
           skills: Sequence[str], quantile: float) -> dict[str, GoalSpec]:
    """Every skill's GoalSpec from the demonstrations' end values (`end_values` of each)."""
    if not 0 < quantile <= 1:
        raise ValueError(f"quantile {quantile} not in (0, 1]")
    floors = robot.goal_floors
    specs = {}
    for skill in skills:
        got = [e[skill] for e in ends if skill in e]
        names = sorted({n for q, _ in got for n in q})
        bands = []
        for name in names:
            v = np.array([q[name] for q, _ in got if name in q], float)
            c = float(np.median(v))
            spread = float(np.quantile(np.abs(v - c), quantile))
            floor = float(floors.get(skill, {}).get(name, 0.0))
            bands.append(Band(name, c, max(spread, floor), spread, floor, float(v.min()),
                              float(v.max())))
        specs[skill] = GoalSpec(skill, tuple(bands), len(got), sum(bool(ev) for _, ev in got))
    return specs

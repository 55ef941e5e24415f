"""Each skill's goal test on the simulator's state: the conditions of task.py (the
demonstrator ends a skill exactly when its condition holds)."""

from __future__ import annotations

from typing import Any

from sas_pipe.robot.panda import task
from sas_pipe.robot.panda.constants import SKILLS


class GoalTest:
    """`reached(ep)`: the skill's goal holds in `ep`'s state; `residual(ep)` how far (m)."""

    def __init__(self, skill: str):
        if skill not in SKILLS:
            raise ValueError(f"unknown skill {skill!r} (the panda's: {', '.join(SKILLS)})")
        self.skill = skill

    def residual(self, ep: Any) -> float:
        return task.residual(self.skill, ep.hand(), ep.puck_xy(), ep.target_xy())

    def reached(self, ep: Any) -> bool:
        return self.residual(ep) <= 0.0

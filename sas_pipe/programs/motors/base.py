"""What every motor program (tau) shares: the level in force m and its change a (DESIGN.md).

A motor program reads the commands the robot was sent and reports, per control step, two
columns per motor variable v:

- `m.<program>.v`: the command level in force when the step's sensors were read, i.e. the
  level set by the last command of an earlier step (part of the state; the paper's m_i);
- `a.<program>.v`: the change of that level this step, this step's command minus m (the
  policy's action; the paper's a_i, "motor increment and decrement commands").

So m of step t+1 is m + a of step t. Every level starts at 0 (a robot at rest: the base
stopped, the arm joints still, the gripper's set-point shut, as the recorder starts it).
Within a step, `update` keeps the latest command of each role; `end_step` (after the step's
features are taken) makes it the level in force. A step with no command message has a null a
(the feature-table contract then rejects the table: a log must carry every step's command).

Ranges: m's are the command limits; a's are +-(hi - lo), the largest change one step can
make between those limits. The commands have no slew limit (the arm PID's output and the
gripper's set-point may jump from one step to the next), so the control rate bounds nothing
tighter than that.
"""

from __future__ import annotations

from typing import Any

from sas_pipe.constants import ACTION_PREFIX
from sas_pipe.programs.program import Program, Range

# How the robot holds a command channel while a program that does not drive it runs the robot
# (the actuators': robot/spangle/actuate.py): a velocity at zero, a set-point at its value at
# the skill's start.
HOLD_ZERO = "zero"
HOLD_START = "start"


class MotorProgram(Program):
    """Subclasses set `variables` and implement `_level_ranges()` and `_levels(role, msg)`."""

    kind = "motor"
    variables: tuple[str, ...]

    def channels(self) -> dict[str, tuple[str, str]]:
        """Each level column's robot command channel ("role.field.entry") and how the robot
        holds that channel while a program that does not drive it runs (HOLD_ZERO or
        HOLD_START). {}: the program does not say, and select's coverage rule leaves it be."""
        return {}

    @property
    def action_prefix(self) -> str:
        """'a.navigation.' for the program whose levels are 'm.navigation.*'."""
        return f"{ACTION_PREFIX}{self.name}."

    def _level_ranges(self) -> dict[str, Range]:
        raise NotImplementedError

    def _levels(self, role: str, msg: Any) -> list[float] | None:
        """The command levels (one per variable) a message of `role` sets, or None."""
        raise NotImplementedError

    def _ranges(self) -> dict[str, Range]:
        return self._level_ranges()

    def columns(self) -> dict[str, Range]:
        """m.<program>.* (levels, the command limits), then a.<program>.* (changes per step)."""
        levels = super().columns()
        changes = {self.action_prefix + v: (-(hi - lo), hi - lo)
                   for v, (lo, hi) in self._level_ranges().items()}
        return {**levels, **changes}

    def level_columns(self) -> list[str]:
        return [self.prefix + v for v in self.variables]

    def action_columns(self) -> list[str]:
        return [self.action_prefix + v for v in self.variables]

    def reset(self) -> None:
        self._level: list[float] = [0.0] * len(self.variables)
        self._command: list[float] | None = None

    @property
    def levels(self) -> list[float]:
        """The levels in force now (m), one per variable."""
        return list(self._level)

    def update(self, role: str, msg: Any) -> None:
        if role in self.roles:
            values = self._levels(role, msg)
            if values is not None:
                self._command = values

    def feature_values(self) -> list[float | None]:
        """The levels m, then the changes a (columns()' order)."""
        level, command = self._level, self._command
        if command is None:
            return [*level, *([None] * len(level))]
        return [*level, *(u - m for u, m in zip(command, level))]

    def end_step(self) -> None:
        if self._command is not None:
            self._level, self._command = self._command, None

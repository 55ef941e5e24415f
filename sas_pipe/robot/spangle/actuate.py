"""A policy's output -> the motor program's command levels -> Spangle's commands.

With the paper's motor programs (select's default, `actions = "increment"`) the policy
outputs a, the change of each command level this step: the level in force m (part of the
state, kept by the motor program from the commands sent) is integrated, m + a, and clipped to
the command limits (the m columns' declared ranges). With `actions = "absolute"` the policy
outputs the levels themselves, clipped likewise. Which one a fit is follows from its action
columns (a.<program>.* or m.<program>.*).

The levels drive the robot as the recorder's demonstrator does: base speed and turn, the arm
joints' and wrist's velocities, and the gripper's opening set-point, which the gripper servo
turns into an opening rate (constants.GRIPPER_SERVO_GAIN_PER_S). What the program does not
command is held: the base stands still, arm joints not commanded get zero velocity (their
velocity motors hold them), and a gripper not commanded keeps the set-point in force at the
segment's start (so a squeeze goes on squeezing: `grasped_arm`'s "wrist and gripper hold the
grasp").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sas_pipe.errors import SasPipeError
from sas_pipe.programs.registry import MOTORS, column_ranges
from sas_pipe.robot.interface import policy_outputs
from sas_pipe.robot.spangle.demonstrator import Command
from sas_pipe.robot.spangle.robot import gripper_rate

FLOAT_MAX = float(np.finfo(np.float64).max)
NO_TARGETS = np.full(4, np.nan)   # a policy has no PID targets for the joints: logged as NaN
NO_TARGETS.flags.writeable = False

# motor program -> its variables' targets: ("base", 0|1) speed/turn, ("arm", i) arm DOF i
# (3 joints + wrist), ("gripper", 0) the opening set-point.
TARGETS: dict[str, tuple[tuple[str, int], ...]] = {
    "navigation": (("base", 0), ("base", 1)),
    "arm": (("arm", 0), ("arm", 1), ("arm", 2), ("arm", 3), ("gripper", 0)),
    "grasped_arm": (("arm", 0), ("arm", 1), ("arm", 2)),
}


@dataclass
class RobotCommand:
    speed_m_s: float
    turn_rad_s: float
    arm_rad_s: np.ndarray     # (4,)
    gripper_m_s: float        # the opening rate the servo sends
    gripper_setpoint_m: float


class Actuator:
    """Drives the robot with motor program `motor`'s levels.

    action_columns: the fit's outputs (its `motor_columns`): the program's a columns
    (increments) or its m columns (absolute levels), in the program's order.
    held_gripper_setpoint_m: the gripper set-point held when the program does not command it.
    """

    def __init__(self, motor: str, action_columns: Sequence[str] | None = None,
                 held_gripper_setpoint_m: float = 0.0):
        if motor not in TARGETS:
            raise SasPipeError(f"evaluate cannot drive motor program {motor!r} (it drives "
                               f"{', '.join(TARGETS)})")
        prog = MOTORS[motor]()
        levels = prog.level_columns()
        if len(levels) != len(TARGETS[motor]):
            raise SasPipeError(f"motor program {motor!r} has {len(levels)} variables, "
                               f"evaluate maps {len(TARGETS[motor])}")
        self.increments, actions = policy_outputs(motor, levels, prog.action_columns(),
                                                  action_columns)
        self.motor, self.level_columns, self.action_columns = motor, levels, actions
        self.lo, self.hi = column_ranges(motor, levels)
        self._lo, self._hi = self.lo.tolist(), self.hi.tolist()
        self.held_gripper_setpoint_m = float(held_gripper_setpoint_m)

    def next_levels(self, levels: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The levels for this step's command: m + a (increments) or u (levels), clipped to
        the command limits; a NaN output (no basis function active) changes nothing (an
        increment of 0) or is a level of 0."""
        m, du = np.asarray(levels, float), np.asarray(u, float)
        if m.shape != du.shape or m.shape != self.lo.shape:
            du = np.nan_to_num(du, nan=0.0)
            return np.clip(m + du if self.increments else du, self.lo, self.hi)
        # np.clip(m + np.nan_to_num(du, nan=0.0), lo, hi) value by value, to the bit (a NaN
        # output is 0, an infinite one the largest finite float; a NaN level stays NaN; the
        # limits compare as np.clip's do, max then min): a few values every control step,
        # where the array operations cost many times the arithmetic
        out = []
        for mi, ui, lo, hi in zip(m.tolist(), du.tolist(), self._lo, self._hi):
            ui = 0.0 if math.isnan(ui) else min(max(ui, -FLOAT_MAX), FLOAT_MAX)
            raw = mi + ui if self.increments else ui
            if not math.isnan(raw):   # the limit first: a tie (0.0, -0.0) gives the limit
                raw = min(hi, max(lo, raw))
            out.append(raw)
        return np.array(out)

    def command(self, levels: np.ndarray, gripper_opening_m: float) -> RobotCommand:
        """The robot command that puts `levels` in force (gripper: through its servo, from the
        measured opening)."""
        levels = np.asarray(levels, float)
        if levels.shape == self.lo.shape:
            # np.clip(levels, lo, hi) value by value, to the bit: with array limits a tie
            # (0.0, -0.0) gives the limit, the lower first; a NaN level stays NaN
            values = [v if math.isnan(v) else min(hi, max(lo, v))
                      for v, lo, hi in zip(levels.tolist(), self._lo, self._hi)]
        else:
            values = np.clip(levels, self.lo, self.hi).tolist()
        cmd = RobotCommand(0.0, 0.0, np.zeros(4), 0.0, self.held_gripper_setpoint_m)
        for value, (kind, i) in zip(values, TARGETS[self.motor]):
            if kind == "base":
                if i == 0:
                    cmd.speed_m_s = float(value)
                else:
                    cmd.turn_rad_s = float(value)
            elif kind == "arm":
                cmd.arm_rad_s[i] = value
            else:
                cmd.gripper_setpoint_m = float(value)
        cmd.gripper_m_s = gripper_rate(cmd.gripper_setpoint_m, gripper_opening_m)
        return cmd


    def drive(self, levels: np.ndarray, ep) -> RobotCommand:
        """`command` from the episode's measured gripper opening (the interface's Actuator)."""
        return self.command(levels, ep.robot.gripper_opening())

    def held(self, cmd: RobotCommand) -> dict[str, float]:
        """What an actuator taking over after `cmd` holds (`Spangle.actuator`'s `held`): the
        gripper set-point in force."""
        return {"gripper_setpoint_m": cmd.gripper_setpoint_m}

    def logged(self, segment: int, cmd: RobotCommand) -> Command:
        """The command as the recorder logs it (a policy has no PID targets for the joints:
        logged as NaN)."""
        return Command(segment, cmd.speed_m_s, cmd.turn_rad_s, cmd.arm_rad_s.copy(),
                       cmd.gripper_m_s, NO_TARGETS, cmd.gripper_setpoint_m)

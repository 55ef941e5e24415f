"""Motor program `arm`: the velocity commands of the arm's `joints` parameter (Spangle's: the 3
arm joints and the wrist), and the gripper's opening set-point (its `gripper` entry)."""

from __future__ import annotations

from typing import Any

from sas_pipe.programs.joints import named_values
from sas_pipe.programs.motors.base import HOLD_START, HOLD_ZERO, MotorProgram
from sas_pipe.programs.params import ProgramParameterError, names, number_pairs, positive
from sas_pipe.programs.program import ROLE_ARM_COMMAND, Range
from sas_pipe.programs.registry import MOTORS


@MOTORS.register
class ArmMotor(MotorProgram):
    """m.arm.<variable> (rad/s): the velocity commands in force of the `joints` parameter (as
    its `variables`), from the `velocity` field of the arm command (what the PID sent the
    motors); m.arm.gripper (m): the gripper's opening set-point in force, from the `position`
    field's `gripper` entry (the gripper is commanded by its opening; its servo makes the
    rate), within `gripper_opening_m`; no gripper variable when `gripper` is "". a.arm.*:
    their change this step (motors/base.py)."""

    name = "arm"
    roles = (ROLE_ARM_COMMAND,)

    def configure(self) -> None:
        kind, name = self.kind, self.name
        self.joints = names(kind, name, "joints", self.param("joints"))
        joint_vars = names(kind, name, "variables", self.param("variables"))
        limits = self.param("velocity_limits_rad_s")
        if not isinstance(limits, list) or len(limits) != len(self.joints) or len(
                joint_vars) != len(self.joints):
            raise ProgramParameterError(kind, name, "velocity_limits_rad_s", "and 'variables' "
                                        f"must have one entry per joint ({len(self.joints)})")
        self.velocity_limits = [positive(kind, name, "velocity_limits_rad_s", v) for v in limits]
        self.gripper = self.param("gripper")
        if not isinstance(self.gripper, str):
            raise ProgramParameterError(kind, name, "gripper", "must be the arm command's "
                                        "gripper entry, or \"\" for none")
        self.variables = joint_vars + (("gripper",) if self.gripper else ())
        if self.gripper:
            (self.gripper_opening_m,) = number_pairs(kind, name, "gripper_opening_m",
                                                     [self.param("gripper_opening_m")], 1)

    def _level_ranges(self) -> dict[str, Range]:
        out = {v: (-lim, lim) for v, lim in zip(self.variables, self.velocity_limits)}
        if self.gripper:
            out[self.variables[-1]] = self.gripper_opening_m
        return out

    def channels(self) -> dict[str, tuple[str, str]]:
        out = {self.prefix + v: (f"{ROLE_ARM_COMMAND}.velocity.{j}", HOLD_ZERO)
               for v, j in zip(self.variables, self.joints)}
        if self.gripper:   # the opening set-point: held where it was when the skill started
            out[self.prefix + self.variables[-1]] = (
                f"{ROLE_ARM_COMMAND}.position.{self.gripper}", HOLD_START)
        return out

    def _levels(self, role: str, msg: Any) -> list[float]:
        values = named_values(msg, "velocity", self.joints, self.label, role)
        if self.gripper:
            values += named_values(msg, "position", (self.gripper,), self.label, role)
        return values

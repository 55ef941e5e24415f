"""A policy's motor variables -> Spangle's commands, within the robot's command limits.

Each motor program commands some of the robot's inputs; the others are held: the base stands
still, arm joints not commanded get zero velocity (their velocity motors hold them), and a
gripper not commanded keeps the command it had at the segment's start (so a squeeze goes on
squeezing: the `grasped_arm` program's "wrist and gripper hold the grasp").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sas_pipe.abstractions.registry import MOTORS
from sas_pipe.errors import SasPipeError

# motor program -> its variables' targets: ("base", 0|1) speed/turn, ("arm", i) arm DOF i
# (3 joints + wrist), ("gripper", 0) the opening rate.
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
    gripper_m_s: float


class Actuator:
    """Maps the (n_vars,) output of a policy for motor program `motor` to a RobotCommand,
    clipped to the program's declared ranges (= the command limits in constants.py)."""

    def __init__(self, motor: str, held_gripper_m_s: float = 0.0):
        if motor not in TARGETS:
            raise SasPipeError(f"evaluate cannot drive motor program {motor!r} (it drives "
                               f"{', '.join(TARGETS)})")
        ranges = list(MOTORS[motor]().columns().values())
        if len(ranges) != len(TARGETS[motor]):
            raise SasPipeError(f"motor program {motor!r} has {len(ranges)} variables, "
                               f"evaluate maps {len(TARGETS[motor])}")
        self.motor = motor
        self.lo = np.array([lo for lo, _ in ranges])
        self.hi = np.array([hi for _, hi in ranges])
        self.held_gripper_m_s = float(held_gripper_m_s)

    def clip(self, u: np.ndarray) -> np.ndarray:
        """Clip to the limits; a NaN output (no basis function active) becomes 0."""
        return np.clip(np.nan_to_num(np.asarray(u, float), nan=0.0), self.lo, self.hi)

    def command(self, u: np.ndarray) -> RobotCommand:
        u = self.clip(u)
        cmd = RobotCommand(0.0, 0.0, np.zeros(4), self.held_gripper_m_s)
        for value, (kind, i) in zip(u, TARGETS[self.motor]):
            if kind == "base":
                if i == 0:
                    cmd.speed_m_s = float(value)
                else:
                    cmd.turn_rad_s = float(value)
            elif kind == "arm":
                cmd.arm_rad_s[i] = value
            else:
                cmd.gripper_m_s = float(value)
        return cmd

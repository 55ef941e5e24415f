"""The demonstrator: a state-feedback controller per skill, switching on sensed events.

Each controller commands a velocity of the fingertip point (P-control on a point computed from
the state), turned into the driven joints' velocities through the 3x3 Jacobian (damped least
squares), scaled into the joints' limit. Skills end when their goal condition (task.py) holds,
phases when a point is reached: no timers.

- reach: over the push-ready point (phase `over`, 0.1 m above it), then down to it (`down`);
  the point moves with the puck, so a puck nudged on the way is followed.
- push: along the line to the target, the fingertip point steered back onto the line behind
  the puck as it drifts (the line is recomputed from the puck's sensed position each step);
  when the fingertip point is REALIGN_M off that point (the puck slid on or turned away), over
  up, over and down to it again (phases `lift`, `round`, `down`), then on pushing.
- retreat: straight up.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sas_pipe.robot.panda import constants as K
from sas_pipe.robot.panda import task

GAIN_PER_S = 4.0           # P gain of the fingertip point's position
MAX_SPEED_M_S = 0.25
PUSH_SPEED_M_S = 0.08
PUSH_LINE_GAIN_PER_S = 3.0
PUSH_MAX_SPEED_M_S = 0.1
REALIGN_M = 0.04   # the fingertip point this far from the line behind the puck: go round
OVER_HEIGHT_M = 0.10
WAYPOINT_TOL_M = 0.02
DAMPING = 0.02
PHASES = {"reach": ("over", "down"), "push": ("push", "lift", "round", "down"),
          "retreat": ("lift",)}


@dataclass
class Command:
    skill: int
    phase: str
    qd: np.ndarray   # velocity commands of the driven joints (rad/s)


def joint_velocities(jac: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Damped least squares qd for fingertip velocity v, scaled into the joints' limit."""
    qd = jac.T @ np.linalg.solve(jac @ jac.T + DAMPING ** 2 * np.eye(3), v)
    peak = float(np.max(np.abs(qd)))
    if peak > K.DRIVEN_VELOCITY_LIMIT_RAD_S:
        qd = qd * (K.DRIVEN_VELOCITY_LIMIT_RAD_S / peak)
    return qd


def toward(hand: np.ndarray, goal: np.ndarray, gain: float = GAIN_PER_S,
           max_speed: float = MAX_SPEED_M_S) -> np.ndarray:
    v = gain * (goal - hand)
    speed = float(np.linalg.norm(v))
    return v * (max_speed / speed) if speed > max_speed else v


class Demonstrator:
    """reach, push, retreat (module docstring); `step()` returns the step's Command."""

    def __init__(self, ep: Any):
        self.ep = ep
        self.skill = 0
        self.phase = 0
        self.done = False
        self.success = False
        self.failure = ""
        self.starts = [0]   # first step of each skill begun

    def state_dict(self) -> dict:
        return {"skill": self.skill, "phase": self.phase, "starts": list(self.starts)}

    def load_state_dict(self, d: dict) -> None:
        self.skill, self.phase, self.starts = int(d["skill"]), int(d["phase"]), list(d["starts"])

    def _next_skill(self, step: int) -> None:
        self.skill += 1
        self.phase = 0
        if self.skill == len(K.SKILLS):
            self.done = self.success = True
            self.skill -= 1
        else:
            self.starts.append(step)

    def step(self, step: int) -> Command:
        """The command of this control step from the skill in force's controller; when that
        skill's goal holds in the state sensed now, this is its last step (the next skill
        begins at step + 1; after the last skill, `done`)."""
        ep = self.ep
        hand, puck, target = ep.hand(), ep.puck_xy(), ep.target_xy()
        name = K.SKILLS[self.skill]
        if name == "reach":
            ready = task.push_ready_point(puck, target)
            over = ready + np.array([0.0, 0.0, OVER_HEIGHT_M])
            if self.phase == 0 and np.linalg.norm(hand - over) < WAYPOINT_TOL_M:
                self.phase = 1
            v = toward(hand, over if self.phase == 0 else ready)
        elif name == "push":
            behind = task.push_ready_point(puck, target)
            err = behind - hand
            if self.phase == 0 and float(np.linalg.norm(err)) > REALIGN_M:
                self.phase = 1   # off the line behind the puck (it slid or turned): go round
            over = behind + np.array([0.0, 0.0, OVER_HEIGHT_M])
            if self.phase == 1:   # up, clear of the puck
                if hand[2] > over[2] - WAYPOINT_TOL_M:
                    self.phase = 2
                v = toward(hand, np.array([hand[0], hand[1], over[2]]))
            if self.phase == 2:   # over the point behind it
                if np.linalg.norm(hand - over) < WAYPOINT_TOL_M:
                    self.phase = 3
                v = toward(hand, over)
            if self.phase == 3:   # down to it
                if np.linalg.norm(err) < task.REACH_TOL_M:
                    self.phase = 0
                v = toward(hand, behind)
            if self.phase == 0:
                # along the line: a set speed, slower near the target; across it: P-control
                # onto the line behind the puck (recomputed from its position every step)
                u = task.push_direction(puck, target)
                along = float(err[:2] @ u)
                lateral = err[:2] - along * u
                dist = float(np.hypot(*(target - puck)))
                speed = PUSH_SPEED_M_S * float(np.clip(dist / 0.06, 0.25, 1.0))
                v = np.array([*(speed * u + PUSH_LINE_GAIN_PER_S * lateral), GAIN_PER_S * err[2]])
                norm = float(np.linalg.norm(v))
                if norm > PUSH_MAX_SPEED_M_S:
                    v *= PUSH_MAX_SPEED_M_S / norm
        else:
            v = toward(hand, np.array([hand[0], hand[1], task.RETREAT_HEIGHT_M + 0.03]))
        cmd = Command(self.skill, PHASES[name][self.phase],
                      joint_velocities(ep.hand_jacobian(), v))
        if task.residual(name, hand, puck, target) <= 0.0:
            self._next_skill(step + 1)
        return cmd

    def skill_spans(self, last_step: int) -> list[list]:
        """[[skill, first step, last step], ...] of the skills performed."""
        out = []
        for i, start in enumerate(self.starts):
            end = self.starts[i + 1] - 1 if i + 1 < len(self.starts) else last_step
            out.append([K.SKILLS[i], start, end])
        return out

"""The demonstrated path and commands of a log, per control step, read from its messages.

The path comes from /tf (the robot's `tracked_frames`, the base and the end effector, in
`world`: exact poses, no noise); the commands are the decoded messages of the robot's command
roles' topics, turned into motor variables by the same motor programs featurize runs (so a
demonstrated action and a policy's action are in the same units and columns).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sas_pipe.errors import InputFileError
from sas_pipe.logs import open_log
from sas_pipe.programs.registry import MOTORS
from sas_pipe.robot.interface import Robot
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS

TF_TOPIC = "/tf"


@dataclass
class DemoTrack:
    """Per control step of the whole log (row = step).

    base_xyz: (n, 3) m, base_yaw: (n,) rad, wrist_xyz: (n, 3) m (world frame; the robot's
    two tracked frames, its base and its end effector); commands: topic -> list of n decoded
    messages (None where a step has none) of the robot's command roles; robot: the log's.
    """

    base_xyz: np.ndarray
    base_yaw: np.ndarray
    wrist_xyz: np.ndarray
    commands: dict[str, list[Any]]
    robot: Robot

    @property
    def n_steps(self) -> int:
        return len(self.base_yaw)

    def actions(self, motor: str, first: int, last: int,
                columns: Sequence[str] | None = None) -> tuple[list[str], np.ndarray]:
        """The demonstrated motor columns of program `motor` over steps first..last:
        (columns, (last - first + 1, n) float64), through the motor program itself, replayed
        from the log's first step (its level in force m depends on every earlier command).
        columns: which of the program's columns (default its a columns, the increments)."""
        prog = MOTORS.build(motor, self.robot.parameters())
        cols = list(columns) if columns is not None else prog.action_columns()
        out = np.full((last - first + 1, len(cols)), np.nan)
        prog.reset()
        for step in range(last + 1):
            for role in prog.roles:
                msg = self.commands[self.robot.topics[role]][step]
                if msg is not None:
                    prog.update(role, msg)
            if step >= first:
                feats = prog.features()
                out[step - first] = [np.nan if feats[c] is None else feats[c] for c in cols]
            prog.end_step()
        return cols, out


def _yaw(q) -> float:
    return float(np.arctan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z)))


def read_track(path: Path, control_rate_hz: float, n_steps: int,
               robot: Robot | None = None) -> DemoTrack:
    """Read the path and commands of a log with `n_steps` control steps at `control_rate_hz`,
    recorded by `robot` (default: the registry's default robot)."""
    robot = robot or ROBOTS[DEFAULT_ROBOT]
    base_frame, tip_frame = robot.tracked_frames[:2]
    base = np.full((n_steps, 3), np.nan)
    yaw = np.full(n_steps, np.nan)
    wrist = np.full((n_steps, 3), np.nan)
    command_topics = [robot.topics[r] for r in robot.command_roles]
    commands: dict[str, list[Any]] = {t: [None] * n_steps for t in command_topics}
    topics = [TF_TOPIC, *command_topics]
    try:
        with open_log(path) as log:
            for topic, t_ns, msg in log.messages(topics):
                step = round(t_ns * control_rate_hz / 1e9)
                if not 0 <= step < n_steps:
                    continue
                if topic == TF_TOPIC:
                    for tf in msg.transforms:
                        tr = tf.transform.translation
                        if tf.child_frame_id == base_frame:
                            base[step] = (tr.x, tr.y, tr.z)
                            yaw[step] = _yaw(tf.transform.rotation)
                        elif tf.child_frame_id == tip_frame:
                            wrist[step] = (tr.x, tr.y, tr.z)
                else:
                    commands[topic][step] = msg
    except OSError as exc:
        raise InputFileError(path, f"cannot read the log ({exc.strerror or exc})") from None
    if np.isnan(yaw).any():
        raise InputFileError(path, f"/tf lacks {base_frame} at some control steps")
    return DemoTrack(base, yaw, wrist, commands, robot)

"""The demonstrated path and commands of a log, per control step, read from its messages.

The path comes from /tf (base_link and wrist_marker in `world`: exact poses, no noise); the
commands are the decoded /spangle/cmd_vel and /spangle/arm/command messages, turned into motor
variables by the same motor programs featurize runs (so a demonstrated action and a policy's
action are in the same units and columns).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sas_pipe import constants as C
from sas_pipe.errors import InputFileError
from sas_pipe.logs import open_log
from sas_pipe.programs.program import ROLE_ARM_COMMAND, ROLE_CMD_VEL
from sas_pipe.programs.registry import MOTORS

MOTOR_ROLE_TOPICS = {ROLE_CMD_VEL: C.TOPIC_CMD_VEL, ROLE_ARM_COMMAND: C.TOPIC_ARM_COMMAND}


@dataclass
class DemoTrack:
    """Per control step of the whole log (row = step).

    base_xyz: (n, 3) m, base_yaw: (n,) rad, wrist_xyz: (n, 3) m (world frame);
    arm_target: (n, 5) the demonstrator's PID targets (/spangle/arm/command position);
    commands: topic -> list of n decoded messages (None where a step has none).
    """

    base_xyz: np.ndarray
    base_yaw: np.ndarray
    wrist_xyz: np.ndarray
    arm_target: np.ndarray
    commands: dict[str, list[Any]]

    @property
    def n_steps(self) -> int:
        return len(self.base_yaw)

    def actions(self, motor: str, first: int, last: int,
                columns: Sequence[str] | None = None) -> tuple[list[str], np.ndarray]:
        """The demonstrated motor columns of program `motor` over steps first..last:
        (columns, (last - first + 1, n) float64), through the motor program itself, replayed
        from the log's first step (its level in force m depends on every earlier command).
        columns: which of the program's columns (default its a columns, the increments)."""
        prog = MOTORS[motor]()
        cols = list(columns) if columns is not None else prog.action_columns()
        out = np.full((last - first + 1, len(cols)), np.nan)
        prog.reset()
        for step in range(last + 1):
            for role in prog.roles:
                msg = self.commands[MOTOR_ROLE_TOPICS[role]][step]
                if msg is not None:
                    prog.update(role, msg)
            if step >= first:
                feats = prog.features()
                out[step - first] = [np.nan if feats[c] is None else feats[c] for c in cols]
            prog.end_step()
        return cols, out


def _yaw(q) -> float:
    return float(np.arctan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z)))


def read_track(path: Path, control_rate_hz: float, n_steps: int) -> DemoTrack:
    """Read the path and commands of a log with `n_steps` control steps at `control_rate_hz`."""
    base = np.full((n_steps, 3), np.nan)
    yaw = np.full(n_steps, np.nan)
    wrist = np.full((n_steps, 3), np.nan)
    target = np.full((n_steps, len(C.ARM_COMMAND_NAMES)), np.nan)
    commands: dict[str, list[Any]] = {t: [None] * n_steps for t in MOTOR_ROLE_TOPICS.values()}
    topics = [C.TOPIC_TF, *MOTOR_ROLE_TOPICS.values()]
    try:
        with open_log(path) as log:
            for topic, t_ns, msg in log.messages(topics):
                step = round(t_ns * control_rate_hz / 1e9)
                if not 0 <= step < n_steps:
                    continue
                if topic == C.TOPIC_TF:
                    for tf in msg.transforms:
                        tr = tf.transform.translation
                        if tf.child_frame_id == C.FRAME_BASE:
                            base[step] = (tr.x, tr.y, tr.z)
                            yaw[step] = _yaw(tf.transform.rotation)
                        elif tf.child_frame_id == C.FRAME_WRIST:
                            wrist[step] = (tr.x, tr.y, tr.z)
                else:
                    commands[topic][step] = msg
                    if topic == C.TOPIC_ARM_COMMAND:
                        target[step] = list(msg.position)
    except OSError as exc:
        raise InputFileError(path, f"cannot read the log ({exc.strerror or exc})") from None
    if np.isnan(yaw).any():
        raise InputFileError(path, f"/tf lacks {C.FRAME_BASE} at some control steps")
    return DemoTrack(base, yaw, wrist, target, commands)

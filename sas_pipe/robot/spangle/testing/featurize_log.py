"""Small synthetic Spangle logs for the featurize tests (and benchmarks/featurize.py), written
by sas_pipe.robot.spangle.testing.logwriter.

Everything a step carries is a simple function of the step index, so tests can compute the
expected features independently: the arm moves linearly, the door rectangle slides right one
pixel per step (drawn only on camera steps, every second step), and the sonar ring is a wall
with a doorway gap.
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from sas_pipe import constants as C
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing import logwriter
from sas_pipe.robot.spangle.testing import messages as M
from sas_pipe.robot.spangle.testing import messages as rosmsgs

DT_NS = logwriter.DT_NS  # 20 Hz
W, H = SC.CAMERA_WIDTH_PX, SC.CAMERA_HEIGHT_PX


def bgr(name: str) -> tuple[int, int, int]:
    r, g, b = SC.BLOB_COLOURS_RGB[name]
    return (round(255 * b), round(255 * g), round(255 * r))


def door_rect(step: int) -> tuple[int, int, int, int]:
    """x0, y0, width, height (px) of the door rectangle in the frame of camera step `step`."""
    return (20 + step, 10, 40, 80)


HANDLE_RECT = (70, 50, 6, 4)
WRIST_RECT = (120, 90, 10, 10)


def image(step: int) -> np.ndarray:
    """Grey background, a shaded door, the handle; the wrist marker only in the first 4 frames."""
    img = np.full((H, W, 3), 128, np.uint8)
    x, y, w, h = door_rect(step)
    # Shading: the door's colour darkened to 70 % over its lower half (hue unchanged).
    cv2.rectangle(img, (x, y), (x + w - 1, y + h // 2 - 1), bgr("door"), -1)
    dark = tuple(int(0.7 * c) for c in bgr("door"))
    cv2.rectangle(img, (x, y + h // 2), (x + w - 1, y + h - 1), dark, -1)
    x, y, w, h = HANDLE_RECT
    cv2.rectangle(img, (x, y), (x + w - 1, y + h - 1), bgr("handle"), -1)
    if step < 8:
        x, y, w, h = WRIST_RECT
        cv2.rectangle(img, (x, y), (x + w - 1, y + h - 1), bgr("wrist"), -1)
    img[5, 5] = bgr("handle")  # a one-pixel speck the clean-up must remove
    return img


def sonar_ranges(step: int) -> list[float]:
    """A wall at 2 m across sonars 20..4 (through 0), no echo at 1..2 (the doorway) and at
    5..19 except an object at 1 m on sonars 10..12."""
    r = [math.inf] * SC.SONAR_COUNT
    for i in (20, 21, 22, 23, 0, 3, 4):
        r[i] = 2.0
    for i in (10, 11, 12):
        r[i] = 1.0 + 0.01 * step
    return r


def joint_positions(step: int) -> dict[str, float]:
    names = SC.WHEEL_JOINTS + SC.ARM_JOINTS + (SC.WRIST_JOINT,) + SC.FINGER_JOINTS
    return {n: 0.01 * step + 0.1 * k for k, n in enumerate(names)}


def arm_command(step: int) -> dict[str, float]:
    return {n: -0.02 * step + 0.05 * k for k, n in enumerate(SC.ARM_COMMAND_NAMES)}


def gripper_setpoint(step: int) -> float:
    """The gripper opens for steps 3..6, shut before and after."""
    return 0.07 if 3 <= step <= 6 else 0.0


def segment_of(step: int, n_steps: int) -> int:
    return min(len(SC.SEGMENTS) - 1, step * len(SC.SEGMENTS) // n_steps)


@dataclass
class LogSpec:
    """What to write; the fields that break things are for the bad-input tests."""

    n_steps: int = 12
    demo_id: str = "demo_0000"
    omit: tuple[str, ...] = ()  # topics not to write
    schema_override: dict[str, str] = field(default_factory=dict)  # topic -> wrong type
    bad_image_step: int | None = None  # this camera step gets undecodable bytes
    image_fn: Callable[[int], np.ndarray] = image
    reversed_order: bool = False  # write the steps last to first (log times unchanged)
    empty: tuple[str, ...] = ()  # topics whose channel is in the log with no message on it

    def write(self, target: Path | io.BytesIO) -> Path | io.BytesIO:
        return write_log(target, self)


def _messages(spec: LogSpec, step: int) -> list[tuple[str, dict[str, Any]]]:
    t = step * DT_NS / 1e9
    q = joint_positions(step)
    u = arm_command(step)
    seg = segment_of(step, spec.n_steps)
    out: list[tuple[str, dict[str, Any]]] = []
    if step % 2 == 0:
        for side, topic in (("left", SC.TOPIC_CAMERA_LEFT_IMAGE), ("right", SC.TOPIC_CAMERA_RIGHT_IMAGE)):
            img = spec.image_fn(step) if side == "left" else spec.image_fn(step)[:, ::-1]
            data = cv2.imencode(".png", img)[1].tobytes()
            if spec.bad_image_step == step and side == "left":
                data = b"\x89PNG\r\n\x1a\n" + b"garbage" * 10
            out.append((topic, {"header": rosmsgs.header(t, f"camera_{side}_optical"),
                                "format": "png", "data": data}))
    out += [
        (SC.TOPIC_JOINT_STATES, M.joint_states(t, q)),
        (SC.TOPIC_SONAR, M.sonar_scan(t, sonar_ranges(step))),
        (SC.TOPIC_CMD_VEL, {"linear": {"x": 0.3 - 0.01 * step, "y": 0.0, "z": 0.0},
                           "angular": {"x": 0.0, "y": 0.0, "z": 0.02 * step}}),
        (SC.TOPIC_ARM_COMMAND, M.arm_command(t, u, gripper_setpoint(step))),
        (SC.TOPIC_CONTACTS, M.no_contacts(t)),
        (C.TOPIC_TF, {"transforms": [{"header": rosmsgs.header(t, SC.FRAME_WORLD),
                                      "child_frame_id": SC.FRAME_BASE,
                                      "transform": {"translation": {"x": 0.0, "y": 0.0, "z": 0.0},
                                                    "rotation": {"x": 0.0, "y": 0.0, "z": 0.0,
                                                                 "w": 1.0}}}]}),
    ]
    # The segment message last for odd steps, first for even ones: the featurizer must not
    # depend on the order within a step.
    seg_msg = (SC.TOPIC_SEGMENT, {"header": rosmsgs.header(t), "index": seg,
                                 "name": SC.SEGMENTS[seg], "phase": "", "phase_index": -1})
    return [seg_msg] + out if step % 2 == 0 else out + [seg_msg]


def _steps(spec: LogSpec):
    steps = range(spec.n_steps)
    for step in reversed(steps) if spec.reversed_order else steps:
        messages = []
        for topic, msg in _messages(spec, step):
            if topic in spec.omit or topic in spec.empty:
                continue
            if topic in spec.schema_override:   # a message of the wrong type's layout
                msg = {"header": rosmsgs.header(0.0), "index": 0, "name": "x", "phase": "",
                       "phase_index": -1}
            messages.append((topic, msg))
        yield step, messages


def write_log(target: Path | io.BytesIO, spec: LogSpec | None = None) -> Path | io.BytesIO:
    spec = spec or LogSpec()
    return logwriter.write_log(target, _steps(spec), demo_id=spec.demo_id,
                               datatypes=spec.schema_override, empty=spec.empty)

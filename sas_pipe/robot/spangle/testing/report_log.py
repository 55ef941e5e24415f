"""Small synthetic Spangle demonstrations for the report tests (and benchmarks/report.py),
written by sas_pipe.robot.spangle.testing.logwriter.

Every message is a simple function of the step, so tests know what the report must contain:
the base drives along +x towards a door at x = 3 m (20 Hz), the cameras (10 Hz) see a blue door
rectangle that grows and a yellow handle, the wrist marker shows in the arm segments, the sonar
ring has a wall ahead, and the six segments take `n_steps // 6` steps each (the last takes the
rest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from sas_pipe import constants as C
from sas_pipe.data_files import data_path
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing import logwriter
from sas_pipe.robot.spangle.testing import messages as M
from sas_pipe.robot.spangle.testing import messages as rosmsgs

DT_NS = logwriter.DT_NS  # 20 Hz control rate
W, H = SC.CAMERA_WIDTH_PX, SC.CAMERA_HEIGHT_PX
K = [100.0, 0.0, W / 2, 0.0, 100.0, H / 2, 0.0, 0.0, 1.0]
FRAMES = (SC.FRAME_BASE, SC.FRAME_DOOR, SC.FRAME_HANDLE, SC.FRAME_WRIST, SC.FRAME_CAMERA_LEFT,
          SC.FRAME_CAMERA_RIGHT)


def _bgr(name: str) -> tuple[int, int, int]:
    r, g, b = SC.BLOB_COLOURS_RGB[name]
    return (round(255 * b), round(255 * g), round(255 * r))


def segment_of(step: int, n_steps: int) -> int:
    return min(len(SC.SEGMENTS) - 1, step // max(1, n_steps // len(SC.SEGMENTS)))


def door_rect(step: int) -> tuple[int, int, int, int]:
    """x0, y0, width, height (px) of the door in the left image at `step`."""
    return (40, 10, 30 + step // 2, 60 + step // 2)


HANDLE_RECT = (90, 60, 8, 4)
# Two walls of the room model: the door wall and a side wall (record's room.json layout).
ROOM_JSON = (b'{"boxes": [{"centre": [3.05, -1.2, 0.7], "half_extents": [0.05, 0.7, 0.7], '
             b'"rgba": [0.78, 0.76, 0.72, 1.0]}, {"centre": [1.0, 2.0, 0.7], '
             b'"half_extents": [2.0, 0.05, 0.7]}]}')
WRIST_RECT = (110, 90, 10, 8)


def image(step: int, n_steps: int, side: str) -> np.ndarray:
    img = np.full((H, W, 3), 128, np.uint8)
    shift = 0 if side == "left" else -10  # the right camera sees everything 10 px to the left
    x, y, w, h = door_rect(step)
    cv2.rectangle(img, (x + shift, y), (x + shift + w - 1, y + h - 1), _bgr("door"), -1)
    x, y, w, h = HANDLE_RECT
    cv2.rectangle(img, (x + shift, y), (x + shift + w - 1, y + h - 1), _bgr("handle"), -1)
    if 1 <= segment_of(step, n_steps) <= 3:
        x, y, w, h = WRIST_RECT
        cv2.rectangle(img, (x + shift, y), (x + shift + w - 1, y + h - 1), _bgr("wrist"), -1)
    return img


def base_x(step: int) -> float:
    return 0.02 * step


def sonar_ranges(step: int) -> list[float]:
    """A wall ahead at 3 - x on sonars 23, 0, 1; no echo elsewhere."""
    r = [math.inf] * SC.SONAR_COUNT
    for i in (23, 0, 1):
        r[i] = 3.0 - base_x(step)
    r[6] = 1.5  # something on the left
    return r


def _tf(t: float, frame: str, xyz: tuple[float, float, float],
        quat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)) -> dict[str, Any]:
    return {"header": rosmsgs.header(t, SC.FRAME_WORLD), "child_frame_id": frame,
            "transform": {"translation": dict(zip("xyz", xyz)),
                          "rotation": dict(zip("xyzw", quat))}}


def _messages(step: int, n_steps: int) -> list[tuple[str, dict[str, Any]]]:
    t = step * DT_NS / 1e9
    seg = segment_of(step, n_steps)
    x = base_x(step)
    q = {n: 0.01 * step * (k + 1) for k, n in enumerate(SC.ARM_JOINTS + (SC.WRIST_JOINT,))}
    q.update({n: 0.0 for n in SC.WHEEL_JOINTS + SC.FINGER_JOINTS})
    u = {n: math.sin(0.2 * step + k) for k, n in enumerate(SC.ARM_COMMAND_NAMES)}
    out: list[tuple[str, dict[str, Any]]] = [
        (SC.TOPIC_SEGMENT, {"header": rosmsgs.header(t), "index": seg, "name": SC.SEGMENTS[seg],
                           "phase": "", "phase_index": -1}),
    ]
    if step % 2 == 0:
        for side, img_topic, info_topic in (
                ("left", SC.TOPIC_CAMERA_LEFT_IMAGE, SC.TOPIC_CAMERA_LEFT_INFO),
                ("right", SC.TOPIC_CAMERA_RIGHT_IMAGE, SC.TOPIC_CAMERA_RIGHT_INFO)):
            data = cv2.imencode(".png", image(step, n_steps, side))[1].tobytes()
            frame = f"camera_{side}_optical"
            out.append((img_topic, {"header": rosmsgs.header(t, frame), "format": "png",
                                    "data": data}))
            out.append((info_topic, {
                "header": rosmsgs.header(t, frame), "height": H, "width": W,
                "distortion_model": "plumb_bob", "d": [0.0] * 5, "k": K,
                "r": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                "p": [100.0, 0, W / 2, 0, 0, 100.0, H / 2, 0, 0, 0, 1.0, 0],
                "binning_x": 0, "binning_y": 0,
                "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0,
                        "do_rectify": False}}))
    # Optical frames look along +x of the base: z forward, x right (-y), y down (-z).
    optical = (-0.5, 0.5, -0.5, 0.5)
    out += [
        (SC.TOPIC_JOINT_STATES, M.joint_states(t, q)),
        (SC.TOPIC_SONAR, M.sonar_scan(t, sonar_ranges(step))),
        (SC.TOPIC_CMD_VEL, {"linear": {"x": 0.4 * math.cos(0.1 * step), "y": 0.0, "z": 0.0},
                           "angular": {"x": 0.0, "y": 0.0, "z": 0.3 * math.sin(0.15 * step)}}),
        (SC.TOPIC_ARM_COMMAND, M.arm_command(t, u)),
        (SC.TOPIC_CONTACTS, M.no_contacts(t)),
        (C.TOPIC_TF, {"transforms": [
            _tf(t, SC.FRAME_BASE, (x, 0.0, 0.0)),
            _tf(t, SC.FRAME_DOOR, (3.0, 0.0, 1.0)),
            _tf(t, SC.FRAME_HANDLE, (2.95, -0.35, 0.9)),
            _tf(t, SC.FRAME_WRIST, (x + 0.5, -0.2, 0.8)),
            _tf(t, SC.FRAME_CAMERA_LEFT, (x + 0.2, 0.05, 0.5), optical),
            _tf(t, SC.FRAME_CAMERA_RIGHT, (x + 0.2, -0.05, 0.5), optical),
        ]}),
    ]
    return out


@dataclass(frozen=True)
class DemoSpec:
    demo_id: str = "demo_0000"
    n_steps: int = 60
    models: bool = True

    def write(self, path: Path) -> Path:
        return write_log(path, self)

    @property
    def n_frames(self) -> int:
        return (self.n_steps + 1) // 2

    def steps_in(self, segment: str) -> int:
        k = SC.SEGMENTS.index(segment)
        return sum(1 for s in range(self.n_steps) if segment_of(s, self.n_steps) == k)


def write_log(path: Path, spec: DemoSpec = DemoSpec()) -> Path:
    # what record attaches: the room and the two URDFs
    models = ([("model/room.json", "application/json", ROOM_JSON)]
              + [(f"model/{name}", C.ATTACHMENT_MEDIA_URDF, data_path(name).read_bytes())
                 for name in ("door.urdf", "spangle.urdf")]) if spec.models else []
    return logwriter.write_log(path, ((step, _messages(step, spec.n_steps))
                                      for step in range(spec.n_steps)),
                               demo_id=spec.demo_id, attachments=models)

"""Shapes for the 3D scene, from the models the log carries as attachments.

A robot's record may attach `model/room.json` (the room's walls and floor as boxes) and URDF
models of itself and its world (Spangle's: `model/door.urdf` and `model/spangle.urdf`). The
report draws the room once and, under each /tf frame, the visual boxes and cylinders of the link
that frame follows (the robot's `frame_models`), so the door swings and the base drives as in
the simulation. A log without the attachments still draws: only the frames' axes are shown.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

ROOM_ATTACHMENT = "model/room.json"


@dataclass(frozen=True)
class Shapes:
    """Boxes and cylinders in one frame (metres). boxes: centres (n, 3), half sizes (n, 3),
    quaternions xyzw (n, 4), colours rgba 0..1 (n, 4); cylinders: centres, quaternions (the
    cylinder's axis is the rotated z axis), lengths (m,), radii (m,), colours."""

    box_centres: np.ndarray
    box_half_sizes: np.ndarray
    box_quats: np.ndarray
    box_rgba: np.ndarray
    cyl_centres: np.ndarray
    cyl_quats: np.ndarray
    cyl_lengths: np.ndarray
    cyl_radii: np.ndarray
    cyl_rgba: np.ndarray

    @property
    def empty(self) -> bool:
        return len(self.box_centres) == 0 and len(self.cyl_centres) == 0


def _shapes(boxes: list[tuple], cyls: list[tuple]) -> Shapes:
    def col(rows, i, width):
        return np.array([r[i] for r in rows], dtype=np.float64).reshape(-1, width)

    return Shapes(col(boxes, 0, 3), col(boxes, 1, 3), col(boxes, 2, 4), col(boxes, 3, 4),
                  col(cyls, 0, 3), col(cyls, 1, 4), col(cyls, 2, 1).ravel(),
                  col(cyls, 3, 1).ravel(), col(cyls, 4, 4))


def room_shapes(data: bytes) -> Shapes:
    """model/room.json: {"boxes": [{"centre", "half_extents", "rgba"}, ...]} in world."""
    doc = json.loads(data)
    grey = (0.7, 0.7, 0.7, 1.0)
    boxes = [(b["centre"], b["half_extents"], (0.0, 0.0, 0.0, 1.0), b.get("rgba", grey))
             for b in doc.get("boxes", [])]
    return _shapes(boxes, [])


def _floats(text: str | None, n: int) -> np.ndarray:
    return np.array([float(v) for v in text.split()] if text else [0.0] * n, dtype=np.float64)


def _pose(el: ET.Element | None) -> tuple[np.ndarray, Rotation]:
    if el is None:
        return np.zeros(3), Rotation.identity()
    return _floats(el.get("xyz"), 3), Rotation.from_euler("xyz", _floats(el.get("rpy"), 3))


def link_shapes(urdf: bytes, link: str, com_frame: bool) -> Shapes:
    """The visual boxes and cylinders of `link`, in the link's URDF frame, or in its inertial
    (centre-of-mass) frame when `com_frame`. An unknown link gives no shapes."""
    root = ET.fromstring(urdf)
    # Named colours are defined once at the top; visuals refer to them by name.
    materials = {m.get("name"): m.find("color") for m in root.findall("material")
                 if m.find("color") is not None}
    node = next((lk for lk in root.iter("link") if lk.get("name") == link), None)
    if node is None:
        return _shapes([], [])
    frame_xyz, frame_rot = _pose(node.find("inertial/origin")) if com_frame else _pose(None)
    to_frame = frame_rot.inv()
    boxes, cyls = [], []
    for vis in node.findall("visual"):
        xyz, rot = _pose(vis.find("origin"))
        centre = to_frame.apply(xyz - frame_xyz)
        quat = (to_frame * rot).as_quat()
        mat = vis.find("material")
        colour = mat.find("color") if mat is not None else None
        if colour is None and mat is not None:
            colour = materials.get(mat.get("name"))
        rgba = _floats(colour.get("rgba"), 4) if colour is not None else np.array([.6, .6, .6, 1])
        geom = vis.find("geometry")
        if geom is None:
            continue
        box, cyl = geom.find("box"), geom.find("cylinder")
        if box is not None:
            boxes.append((centre, _floats(box.get("size"), 3) / 2, quat, rgba))
        elif cyl is not None:
            cyls.append((centre, quat, [float(cyl.get("length"))], [float(cyl.get("radius"))],
                         rgba))
    return _shapes(boxes, cyls)


def frame_shapes(attachments: dict[str, bytes],
                 frame_models: Mapping[str, tuple[str, str, bool]]) -> dict[str, Shapes]:
    """Shapes under each /tf frame that has a model in the log's attachments. frame_models:
    /tf frame -> (attachment, link, whether the frame is the link's centre of mass rather than
    its URDF frame), the log's robot's `frame_models`."""
    out = {}
    for frame, (name, link, com) in frame_models.items():
        if name in attachments:
            try:
                shapes = link_shapes(attachments[name], link, com)
            except (ET.ParseError, ValueError, TypeError):
                continue  # a damaged model only costs the picture, never the report
            if not shapes.empty:
                out[frame] = shapes
    return out

"""Pieces every robot's log writer shares: the media types of the attachments (a skill start's
saved state and its snapshot) and geometry_msgs fields from numpy vectors."""

from __future__ import annotations

MEDIA_JSON = "application/json"
MEDIA_BULLET = "application/octet-stream"


def vector3(v) -> dict[str, float]:
    """geometry_msgs/Vector3 (or Point) fields of a 3-vector."""
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def quaternion(q) -> dict[str, float]:
    """geometry_msgs/Quaternion fields of an (x, y, z, w) quaternion."""
    return {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}

"""Fast CDR (little-endian, XCDR1 plain) encoders for the message types the recorder writes.

mcap-ros2-support's generic encoder walks each message field by field in Python (about 0.5 ms
per message, a quarter of the recorder's time without cameras). These encoders pack the same
bytes with `struct` from the same dicts; `tests/record/test_cdr.py` checks them byte for byte
against mcap-ros2-support for every type, so the logs decode with any ROS 2 reader.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

_HEADER = b"\x00\x01\x00\x00"   # CDR_LE encapsulation, options 0


class _Buf:
    """A CDR byte buffer; alignment is relative to the end of the 4-byte encapsulation header."""

    __slots__ = ("b",)

    def __init__(self) -> None:
        self.b = bytearray(_HEADER)

    def align(self, n: int) -> None:
        pad = -(len(self.b) - 4) % n
        if pad:
            self.b += b"\x00" * pad

    def u32(self, v: int) -> None:
        self.align(4)
        self.b += struct.pack("<I", v)

    def i32(self, v: int) -> None:
        self.align(4)
        self.b += struct.pack("<i", v)

    def f32(self, v: float) -> None:
        self.align(4)
        self.b += struct.pack("<f", v)

    def f64s(self, vals) -> None:
        """Consecutive float64 fields or a fixed-size float64 array (no length)."""
        if len(vals):
            self.align(8)
            self.b += struct.pack(f"<{len(vals)}d", *vals)

    def boolean(self, v: bool) -> None:
        self.b.append(1 if v else 0)

    def string(self, s: str) -> None:
        data = s.encode("utf-8")
        self.u32(len(data) + 1)
        self.b += data
        self.b.append(0)

    def strings(self, vals) -> None:
        self.u32(len(vals))
        for s in vals:
            self.string(s)

    def f64_seq(self, vals) -> None:
        self.u32(len(vals))
        self.f64s(vals)

    def f32_seq(self, vals) -> None:
        self.u32(len(vals))
        if len(vals):
            self.b += struct.pack(f"<{len(vals)}f", *vals)

    def bool_seq(self, vals) -> None:
        self.u32(len(vals))
        self.b += bytes(1 if v else 0 for v in vals)

    def u8_seq(self, data: bytes) -> None:
        self.u32(len(data))
        self.b += data

    def header(self, h: dict[str, Any]) -> None:
        self.i32(h["stamp"]["sec"])
        self.u32(h["stamp"]["nanosec"])
        self.string(h["frame_id"])

    def vec3(self, v: dict[str, float]) -> None:
        self.f64s((v["x"], v["y"], v["z"]))


def _joint_state(m: dict[str, Any]) -> bytes:
    b = _Buf()
    b.header(m["header"])
    b.strings(m["name"])
    b.f64_seq(m["position"])
    b.f64_seq(m["velocity"])
    b.f64_seq(m["effort"])
    return bytes(b.b)


def _laser_scan(m: dict[str, Any]) -> bytes:
    b = _Buf()
    b.header(m["header"])
    for key in ("angle_min", "angle_max", "angle_increment", "time_increment", "scan_time",
                "range_min", "range_max"):
        b.f32(m[key])
    b.f32_seq(m["ranges"])
    b.f32_seq(m["intensities"])
    return bytes(b.b)


def _twist(m: dict[str, Any]) -> bytes:
    b = _Buf()
    b.vec3(m["linear"])
    b.vec3(m["angular"])
    return bytes(b.b)


def _contacts(m: dict[str, Any]) -> bytes:
    b = _Buf()
    b.header(m["header"])
    b.boolean(m["gripper_touch"])
    b.boolean(m["gripper_beam"])
    b.strings(m["name"])
    b.bool_seq(m["in_contact"])
    b.f64_seq(m["normal_force"])
    return bytes(b.b)


def _segment(m: dict[str, Any]) -> bytes:
    b = _Buf()
    b.header(m["header"])
    b.i32(m["index"])
    b.string(m["name"])
    return bytes(b.b)


def _tf(m: dict[str, Any]) -> bytes:
    b = _Buf()
    b.u32(len(m["transforms"]))
    for x in m["transforms"]:
        b.header(x["header"])
        b.string(x["child_frame_id"])
        b.vec3(x["transform"]["translation"])
        r = x["transform"]["rotation"]
        b.f64s((r["x"], r["y"], r["z"], r["w"]))
    return bytes(b.b)


def _compressed_image(m: dict[str, Any]) -> bytes:
    b = _Buf()
    b.header(m["header"])
    b.string(m["format"])
    b.u8_seq(bytes(m["data"]))
    return bytes(b.b)


def _camera_info(m: dict[str, Any]) -> bytes:
    b = _Buf()
    b.header(m["header"])
    b.u32(m["height"])
    b.u32(m["width"])
    b.string(m["distortion_model"])
    b.f64_seq(m["d"])
    b.f64s(m["k"])
    b.f64s(m["r"])
    b.f64s(m["p"])
    b.u32(m["binning_x"])
    b.u32(m["binning_y"])
    roi = m["roi"]
    for key in ("x_offset", "y_offset", "height", "width"):
        b.u32(roi[key])
    b.boolean(roi["do_rectify"])
    return bytes(b.b)


ENCODERS: dict[str, Callable[[dict[str, Any]], bytes]] = {
    "sensor_msgs/msg/JointState": _joint_state,
    "sensor_msgs/msg/LaserScan": _laser_scan,
    "geometry_msgs/msg/Twist": _twist,
    "sas_pipe_msgs/msg/Contacts": _contacts,
    "sas_pipe_msgs/msg/Segment": _segment,
    "tf2_msgs/msg/TFMessage": _tf,
    "sensor_msgs/msg/CompressedImage": _compressed_image,
    "sensor_msgs/msg/CameraInfo": _camera_info,
}


def encode(datatype: str, message: dict[str, Any]) -> bytes:
    """CDR bytes of `message` (a dict shaped like the ROS 2 type) for `datatype`."""
    return ENCODERS[datatype](message)

"""Plain-dict ROS 2 messages of the Spangle channels, as the synthetic logs write them.

One place for the message layout the two synthetic demonstrations share (featurize_log,
report_log); each keeps its own values. The
synthetic logs are written, and test logs read back, with mcap-ros2-support's own encoder and
decoder (`make_writer`, `make_reader`): an implementation independent of the project's
rosbags-based reader and writer (sas_pipe.logs), from the same .msg definitions (`msgdef`).
Header stamps here are on simulation time (a log without a recording start time).
"""

from __future__ import annotations

import math
from typing import Any

from sas_pipe.logs import msgdef
from sas_pipe.robot.spangle import constants as SC

__all__ = ["header", "make_reader", "make_writer", "msgdef", "stamp"]


def stamp(t_s: float) -> dict[str, int]:
    """A builtin_interfaces/Time for a simulation time in seconds."""
    ns = round(t_s * 1e9)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def header(t_s: float, frame_id: str = "") -> dict[str, Any]:
    return {"stamp": stamp(t_s), "frame_id": frame_id}


def make_writer(output):
    """An mcap_ros2 Writer on an open binary stream (the caller owns the stream)."""
    from mcap_ros2.writer import Writer

    return Writer(output)


def make_reader(stream):
    """An MCAP reader on an open binary stream that decodes with mcap-ros2-support."""
    from mcap.reader import make_reader as _make_reader
    from mcap_ros2.decoder import DecoderFactory

    return _make_reader(stream, decoder_factories=[DecoderFactory()])


def joint_states(t: float, q: dict[str, float]) -> dict[str, Any]:
    """/spangle/joint_states: positions by joint name, zero velocity and effort."""
    return {"header": header(t), "name": list(q), "position": list(q.values()),
            "velocity": [0.0] * len(q), "effort": [0.0] * len(q)}


def sonar_scan(t: float, ranges: list[float]) -> dict[str, Any]:
    """/spangle/sonar: the 24-sonar ring, angle_min 0, counter-clockwise from the base's front."""
    return {"header": header(t, SC.FRAME_BASE), "angle_min": 0.0,
            "angle_max": 2 * math.pi * 23 / 24, "angle_increment": 2 * math.pi / 24,
            "time_increment": 0.0, "scan_time": 0.05, "range_min": 0.05,
            "range_max": SC.SONAR_MAX_RANGE_M, "ranges": ranges, "intensities": []}


def arm_command(t: float, u: dict[str, float], gripper_setpoint: float = 0.0) -> dict[str, Any]:
    """/spangle/arm/command: commanded velocities by name, and in `position` the PID targets
    (0 here) with the gripper's opening set-point under the name "gripper"."""
    position = [gripper_setpoint if n == "gripper" else 0.0 for n in u]
    return {"header": header(t), "name": list(u), "position": position,
            "velocity": list(u.values()), "effort": []}


def no_contacts(t: float) -> dict[str, Any]:
    """/spangle/contacts with nothing touching."""
    n = len(SC.CONTACT_SENSORS)
    return {"header": header(t), "gripper_touch": False, "gripper_beam": False,
            "name": list(SC.CONTACT_SENSORS), "in_contact": [False] * n,
            "normal_force": [0.0] * n}

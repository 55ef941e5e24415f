"""ROS 2 message definitions (ros2msg text) for every schema sas-pipe writes to MCAP.

The text is what rosbag2 writes into an MCAP schema record: the message's own definition,
then each dependency after a line of '=' and a 'MSG: pkg/Type' line. Foxglove, ROS 2 tools and
mcap-ros2-support all decode from it, so a log carries everything needed to read it.
Also here: the reader and writer factories shared by every stage that touches a log.
"""

from __future__ import annotations

from typing import IO, Any

_SEP = "=" * 80

# Plain definitions, keyed by the short 'pkg/Type' used inside definitions.
_DEFS: dict[str, str] = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    "geometry_msgs/Transform": (
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
    ),
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"
    ),
    "geometry_msgs/Twist": "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "sensor_msgs/RegionOfInterest": (
        "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
    ),
    "sensor_msgs/CameraInfo": (
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
        "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n"
        "uint32 binning_y\nsensor_msgs/RegionOfInterest roi\n"
    ),
    "sensor_msgs/LaserScan": (
        "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\n"
        "float32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\n"
        "float32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities\n"
    ),
    "sensor_msgs/JointState": (
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort\n"
    ),
    # The project's own types. Contacts: the gripper's touch and beam sensors, then one entry per
    # collision sensor on the arm, wrist and fingers (name, whether touching, normal force in N).
    "sas_pipe_msgs/Contacts": (
        "std_msgs/Header header\nbool gripper_touch\nbool gripper_beam\nstring[] name\n"
        "bool[] in_contact\nfloat64[] normal_force\n"
    ),
    # Segment: the demonstrator's current skill segment (index into SEGMENTS, and its name).
    "sas_pipe_msgs/Segment": "std_msgs/Header header\nint32 index\nstring name\n",
}


def _short(datatype: str) -> str:
    """'sensor_msgs/msg/LaserScan' -> 'sensor_msgs/LaserScan'."""
    return datatype.replace("/msg/", "/")


def _deps(short: str, seen: list[str]) -> None:
    for line in _DEFS[short].splitlines():
        field_type = line.split()[0].split("[")[0]
        if "/" in field_type and field_type not in seen:
            seen.append(field_type)
            _deps(field_type, seen)


def msgdef(datatype: str) -> str:
    """The full ros2msg schema text for a type such as 'sensor_msgs/msg/LaserScan'."""
    short = _short(datatype)
    if short not in _DEFS:
        raise KeyError(f"no message definition for {datatype}")
    deps: list[str] = []
    _deps(short, deps)
    parts = [_DEFS[short]]
    for dep in deps:
        parts.append(f"{_SEP}\nMSG: {dep}\n{_DEFS[dep]}")
    return "\n".join(parts)


def stamp(t_s: float) -> dict[str, int]:
    """A builtin_interfaces/Time for a simulation time in seconds."""
    ns = round(t_s * 1e9)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def header(t_s: float, frame_id: str = "") -> dict[str, Any]:
    return {"stamp": stamp(t_s), "frame_id": frame_id}


def make_writer(output: IO[bytes]):
    """An mcap_ros2 Writer on an open binary stream (the caller owns the stream)."""
    from mcap_ros2.writer import Writer

    return Writer(output)


def make_reader(stream: IO[bytes]):
    """An MCAP reader on an open binary stream that decodes ROS 2 (CDR) messages."""
    from mcap.reader import make_reader as _make_reader
    from mcap_ros2.decoder import DecoderFactory

    return _make_reader(stream, decoder_factories=[DecoderFactory()])

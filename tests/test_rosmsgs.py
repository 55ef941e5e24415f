"""Every schema sas-pipe writes round-trips through mcap-ros2-support's encoder and decoder."""

import io
import math

import pytest

from sas_pipe import constants as C
from sas_pipe import rosmsgs

VEC = {"x": 1.0, "y": -2.0, "z": 0.5}
SAMPLES = {
    "sensor_msgs/msg/CompressedImage": {"header": rosmsgs.header(0.1, "cam"), "format": "png",
                                        "data": b"\x89PNG"},
    "sensor_msgs/msg/CameraInfo": {
        "header": rosmsgs.header(0.1, "cam"), "height": 120, "width": 160,
        "distortion_model": "plumb_bob", "d": [0.0] * 5, "k": [float(i) for i in range(9)],
        "r": [0.0] * 9, "p": [float(i) for i in range(12)], "binning_x": 0, "binning_y": 0,
        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}},
    "sensor_msgs/msg/LaserScan": {
        "header": rosmsgs.header(0.1, "base_link"), "angle_min": 0.0,
        "angle_max": 2 * math.pi * 23 / 24, "angle_increment": 2 * math.pi / 24,
        "time_increment": 0.0, "scan_time": 0.05, "range_min": 0.05, "range_max": 5.0,
        "ranges": [1.5] * 23 + [math.inf], "intensities": []},
    "sensor_msgs/msg/JointState": {"header": rosmsgs.header(0.1), "name": ["a", "b"],
                                   "position": [0.1, 0.2], "velocity": [0.0, 1.0],
                                   "effort": [3.0, 4.0]},
    "geometry_msgs/msg/Twist": {"linear": VEC, "angular": VEC},
    "tf2_msgs/msg/TFMessage": {"transforms": [{
        "header": rosmsgs.header(0.1, "world"), "child_frame_id": "base_link",
        "transform": {"translation": VEC, "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}]},
    "sas_pipe_msgs/msg/Contacts": {"header": rosmsgs.header(0.1), "gripper_touch": True,
                                   "gripper_beam": False, "name": ["wrist"],
                                   "in_contact": [True], "normal_force": [2.5]},
    "sas_pipe_msgs/msg/Segment": {"header": rosmsgs.header(0.1), "index": 2, "name": "turn"},
}


def test_every_topic_type_has_a_sample():
    assert set(C.TOPIC_TYPES.values()) == set(SAMPLES)


@pytest.mark.parametrize("datatype", sorted(SAMPLES))
def test_round_trip(datatype):
    buf = io.BytesIO()
    writer = rosmsgs.make_writer(buf)
    schema = writer.register_msgdef(datatype, rosmsgs.msgdef(datatype))
    writer.write_message("/x", schema, SAMPLES[datatype], log_time=100_000_000)
    writer.finish()
    buf.seek(0)
    ((schema_r, channel, message, decoded),) = list(
        rosmsgs.make_reader(buf).iter_decoded_messages())
    assert schema_r.name == datatype and channel.message_encoding == "cdr"
    assert message.log_time == 100_000_000
    for key, value in SAMPLES[datatype].items():
        if key in ("header", "linear", "angular", "transforms", "roi"):
            continue
        got = getattr(decoded, key)
        if isinstance(value, bytes):
            got = bytes(got)
        # LaserScan fields are float32 on the wire: compare at float32 precision.
        if isinstance(value, list) and value and isinstance(value[0], float):
            assert list(got) == pytest.approx(value, rel=1e-6)
        elif isinstance(value, float):
            assert got == pytest.approx(value, rel=1e-6)
        else:
            assert (list(got) if isinstance(value, list) else got) == value


def test_stamp_splits_seconds_exactly():
    assert rosmsgs.stamp(12.05) == {"sec": 12, "nanosec": 50_000_000}


def test_unknown_type_is_refused():
    with pytest.raises(KeyError):
        rosmsgs.msgdef("foo_msgs/msg/Bar")

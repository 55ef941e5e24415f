"""The message types (sas_pipe.logs.types): every schema the logs use, serialized by the
rosbags typestore, is byte for byte what mcap-ros2-support's independent encoder writes from the
same definition text, and decodes back to the same values with both decoders. The project's own
types come from the .msg files of ros/sas_pipe_msgs, and nowhere else."""

import io
import math
import re
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import TypesysError

from sas_pipe import constants as C
from sas_pipe.logs import decode, msgdef, type_hash, typestore
from sas_pipe.logs.types import build, msg_dir, qos_yaml
from sas_pipe.logs.writer import stamp
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing import messages as M

ROOT = Path(__file__).resolve().parents[1]

VEC = {"x": 1.0, "y": -2.0, "z": 0.5}
SAMPLES = {
    "sensor_msgs/msg/CompressedImage": {"header": M.header(0.1, "cam"), "format": "png",
                                        "data": b"\x89PNG"},
    "sensor_msgs/msg/CameraInfo": {
        "header": M.header(0.1, "cam"), "height": 120, "width": 160,
        "distortion_model": "plumb_bob", "d": [0.0] * 5, "k": [float(i) for i in range(9)],
        "r": [0.0] * 9, "p": [float(i) for i in range(12)], "binning_x": 0, "binning_y": 0,
        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}},
    "sensor_msgs/msg/LaserScan": {
        "header": M.header(0.1, "base_link"), "angle_min": 0.0,
        "angle_max": 2 * math.pi * 23 / 24, "angle_increment": 2 * math.pi / 24,
        "time_increment": 0.0, "scan_time": 0.05, "range_min": 0.05, "range_max": 5.0,
        "ranges": [1.5] * 23 + [math.inf], "intensities": []},
    "sensor_msgs/msg/JointState": {"header": M.header(0.1), "name": ["a", "b"],
                                   "position": [0.1, 0.2], "velocity": [0.0, 1.0],
                                   "effort": [3.0, 4.0]},
    # distinct vectors, so that a decoder swapping fields or dropping one is caught
    "geometry_msgs/msg/Twist": {"linear": VEC, "angular": {"x": 0.25, "y": 0.0, "z": -1.5}},
    "tf2_msgs/msg/TFMessage": {"transforms": [{
        "header": M.header(0.1, "world"), "child_frame_id": "base_link",
        "transform": {"translation": VEC, "rotation": {"x": 0.0, "y": 0.0, "z": 0.6, "w": 0.8}}},
        {"header": M.header(0.2, "world"), "child_frame_id": "door",
         "transform": {"translation": {"x": 3.0, "y": 0.5, "z": 1.0},
                       "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}]},
    "sas_pipe_msgs/msg/Contacts": {"header": M.header(0.1), "gripper_touch": True,
                                   "gripper_beam": False, "name": ["wrist"],
                                   "in_contact": [True], "normal_force": [2.5]},
    "sas_pipe_msgs/msg/Segment": {"header": M.header(0.1), "index": 2, "name": "turn",
                                  "phase": "turn.turn", "phase_index": 6},
}



def test_every_topic_type_has_a_sample():
    assert set(SC.TOPIC_TYPES.values()) == set(SAMPLES)


def _mcap_ros2_bytes(datatype: str, message: dict) -> bytes:
    """The message's CDR bytes as mcap-ros2-support's own encoder writes them."""
    buf = io.BytesIO()
    writer = M.make_writer(buf)
    schema = writer.register_msgdef(datatype, msgdef(datatype))
    writer.write_message("/x", schema, message, log_time=100_000_000)
    writer.finish()
    buf.seek(0)
    from mcap.reader import make_reader

    ((_, _, record),) = list(make_reader(buf).iter_messages())
    return bytes(record.data)


@pytest.mark.parametrize("datatype", sorted(SAMPLES))
def test_typestore_bytes_equal_an_independent_encoder(datatype):
    ours = bytes(typestore().serialize_cdr(build(datatype, SAMPLES[datatype]), datatype))
    assert ours == _mcap_ros2_bytes(datatype, SAMPLES[datatype])


@pytest.mark.parametrize("datatype", sorted(SAMPLES))
def test_round_trip_through_both_decoders(datatype):
    data = _mcap_ros2_bytes(datatype, SAMPLES[datatype])
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=1, name=datatype, encoding="ros2msg", data=msgdef(datatype).encode())
    theirs = DecoderFactory().decoder_for("cdr", schema)(data)
    ours = decode(datatype, data)
    _same(SAMPLES[datatype], ours, theirs, datatype)


def _same(value, got, other, where: str) -> None:
    """Both decoded messages hold `value`, recursing into nested messages and sequences of
    them (Twist's vectors, TFMessage's transforms, headers, CameraInfo's roi)."""
    if isinstance(value, dict):
        for key, sub in value.items():
            _same(sub, getattr(got, key), getattr(other, key), f"{where}.{key}")
    elif isinstance(value, bytes):
        assert bytes(got) == bytes(other) == value, where
    elif isinstance(value, list) and value and isinstance(value[0], dict):
        assert len(got) == len(other) == len(value), where
        for k, sub in enumerate(value):
            _same(sub, got[k], other[k], f"{where}[{k}]")
    elif isinstance(value, list):
        assert len(got) == len(other) == len(value), where
        if all(isinstance(v, str) for v in value):
            assert list(got) == list(other) == value, where  # names: exact
        else:
            # LaserScan fields are float32 on the wire: compare at float32 precision.
            assert list(np.asarray(got).tolist()) == list(other), where
            assert list(other) == pytest.approx(value, rel=1e-6), where
    elif isinstance(value, (str, bool)):
        assert got == other == value, where
    else:
        assert got == other == pytest.approx(value, rel=1e-6), where


def test_nested_fields_are_compared():
    """The comparison above reaches the nested values: a Twist whose angular.z differs fails."""
    datatype = "geometry_msgs/msg/Twist"
    data = _mcap_ros2_bytes(datatype, SAMPLES[datatype])
    changed = {"linear": VEC, "angular": {"x": 0.25, "y": 0.0, "z": 7.0}}
    ours = decode(datatype, data)
    with pytest.raises(AssertionError, match="angular.z"):
        _same(changed, ours, ours, datatype)


def test_own_types_come_from_the_ros_package_msg_files():
    folder = ROOT / "ros" / "sas_pipe_msgs" / "msg"
    assert msg_dir() == folder
    cmake = (ROOT / "ros" / "sas_pipe_msgs" / "CMakeLists.txt").read_text()
    listed = set(re.findall(r'"msg/(\w+)\.msg"', cmake))
    assert listed == {p.stem for p in folder.glob("*.msg")} == {"Contacts", "Segment"}
    own = {t.split("/")[-1] for t in SC.TOPIC_TYPES.values() if t.startswith("sas_pipe_msgs/")}
    assert own == listed
    for name in listed:  # every field line of the .msg file is in the schema text
        fields = [ln.split("#")[0].strip() for ln in (folder / f"{name}.msg").read_text()
                  .splitlines() if ln.split("#")[0].strip()]
        assert msgdef(f"sas_pipe_msgs/msg/{name}").split("=" * 80)[0].split("\n")[:-1] == fields


def test_type_hashes_and_qos():
    for datatype in SAMPLES:
        assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", type_hash(datatype))
    # Jazzy's published hash of sensor_msgs/msg/LaserScan (ros2 interface show --hash)
    assert type_hash("sensor_msgs/msg/LaserScan") == (
        "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828")
    text = qos_yaml(SC.TOPIC_SONAR)
    assert "reliability: reliable" in text and "depth: 10" in text and "history: keep_last" in text
    assert "depth: 100" in qos_yaml(C.TOPIC_TF)


def test_stamp_splits_seconds_exactly():
    assert stamp(1_000_000_000, 12.05) == {"sec": 13, "nanosec": 50_000_000}
    assert M.stamp(12.05) == {"sec": 12, "nanosec": 50_000_000}


def test_unknown_type_is_refused():
    with pytest.raises(TypesysError):
        msgdef("foo_msgs/msg/Bar")

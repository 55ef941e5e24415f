"""The recorder's struct-based CDR encoders give exactly mcap-ros2-support's bytes."""

from __future__ import annotations

import io
import math

import pytest
from mcap_ros2._dynamic import serialize_dynamic

from sas_pipe import constants as C
from sas_pipe.record import cdr
from sas_pipe.record.config import RecordConfig
from sas_pipe.record.mcap_log import McapSink, make_log_writer, record_demo
from sas_pipe.rosmsgs import header, msgdef


def _reference(datatype: str):
    return serialize_dynamic(datatype, msgdef(datatype))[datatype]


def test_every_topic_type_has_an_encoder():
    assert set(C.TOPIC_TYPES.values()) <= set(cdr.ENCODERS)


@pytest.mark.parametrize("frame", ["", "base_link", "camera_left_optical"])
def test_odd_lengths_and_alignment(frame):
    """Strings of every length mod 8 before float64 data exercise the padding rules."""
    for n in range(9):
        msg = {"header": header(1.25, frame + "x" * n), "name": ["a" * k for k in range(n)],
               "position": [0.1 * k for k in range(n)], "velocity": [], "effort": [math.pi] * n}
        dtype = "sensor_msgs/msg/JointState"
        assert cdr.encode(dtype, msg) == _reference(dtype)(msg)
        scan = {"header": header(0.05, frame), "angle_min": 0.0, "angle_max": 6.0,
                "angle_increment": 0.26, "time_increment": 0.0, "scan_time": 0.05,
                "range_min": 0.02, "range_max": 5.0, "ranges": [1.0] * n + [math.inf],
                "intensities": []}
        assert cdr.encode("sensor_msgs/msg/LaserScan", scan) == \
            _reference("sensor_msgs/msg/LaserScan")(scan)


def test_recorded_messages_match_the_reference_encoder(monkeypatch):
    """Every message of a short real demonstration (cameras on) encodes identically."""
    seen: dict[str, int] = {}
    refs = {dtype: _reference(dtype) for dtype in set(C.TOPIC_TYPES.values())}
    original = McapSink._write

    def checked(self, topic, msg, t_ns):
        dtype = C.TOPIC_TYPES[topic]
        assert cdr.encode(dtype, msg) == refs[dtype](msg), topic
        seen[topic] = seen.get(topic, 0) + 1
        original(self, topic, msg, t_ns)

    monkeypatch.setattr(McapSink, "_write", checked)
    writer = make_log_writer(io.BytesIO())
    record_demo(writer, 2, RecordConfig(max_duration_s=5.0))
    writer.finish()
    assert set(seen) == set(C.TOPIC_TYPES)


def test_same_messages_through_mcap_ros2_support_writer():
    """The recorder also writes through mcap-ros2-support's Writer; every message's topic, time
    and bytes are the same as through the fast path."""
    from mcap.reader import make_reader

    from sas_pipe.rosmsgs import make_writer

    cfg = RecordConfig(max_duration_s=5.0)
    logs = []
    for factory in (make_log_writer, make_writer):
        buf = io.BytesIO()
        writer = factory(buf)
        record_demo(writer, 1, cfg)
        writer.finish()
        reader = make_reader(io.BytesIO(buf.getvalue()))
        logs.append([(ch.topic, m.log_time, m.publish_time, m.sequence, m.data)
                     for _, ch, m in reader.iter_messages(log_time_order=False)])
    assert len(logs[0]) > 500 and logs[0] == logs[1]

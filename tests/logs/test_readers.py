"""Three independent readers read every message of a new log (seed 0, recorded once per suite):
rosbags (through sas_pipe.logs), the mcap reader with mcap-ros2-support's decoder, and Rerun's
MCAP import (`rerun mcap convert`, read back with Rerun's own .rrd reader). Also what a log
declares as rosbag2 does: QoS profiles and type hashes per channel, times on a real epoch."""

from __future__ import annotations

import collections
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from ruamel.yaml import YAML

from sas_pipe import constants as C
from sas_pipe.logs import open_log, type_hash
from sas_pipe.logs.writer import EPOCH_NS, start_time_ns
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing.messages import make_reader as mcap_ros2_reader

DEMO = "demo-000000.mcap"


@pytest.fixture(scope="module")
def counts(recorded_logs):
    """topic -> message count, from the MCAP summary's statistics."""
    with (recorded_logs / DEMO).open("rb") as f:
        summary = make_reader(f).get_summary()
    by_id = {c.id: c.topic for c in summary.channels.values()}
    return {by_id[k]: v for k, v in summary.statistics.channel_message_counts.items()}


def test_rosbags_reads_every_message(recorded_logs, counts):
    got = collections.Counter()
    with open_log(recorded_logs / DEMO) as log:
        assert log.counts == counts
        last = -1
        for topic, t, msg in log.messages():
            assert t >= last and type(msg).__name__.endswith(log.topics[topic].split("/")[-1])
            last = t
            got[topic] += 1
    assert dict(got) == counts and set(counts) == set(SC.TOPIC_TYPES)


def test_mcap_ros2_support_reads_every_message(recorded_logs, counts):
    got = collections.Counter()
    with (recorded_logs / DEMO).open("rb") as f:
        for schema, channel, _, msg in mcap_ros2_reader(f).iter_decoded_messages():
            assert schema.name == SC.TOPIC_TYPES[channel.topic] and msg is not None
            got[channel.topic] += 1
    assert dict(got) == counts


def _rerun() -> str:
    exe = Path(sys.executable).with_name("rerun")
    return str(exe) if exe.exists() else (shutil.which("rerun") or "rerun")


def test_rerun_mcap_import_reads_every_message(recorded_logs, counts, tmp_path):
    from sas_pipe.report.readback import read_recording

    rrd = tmp_path / "log.rrd"
    subprocess.run([_rerun(), "mcap", "convert", str(recorded_logs / DEMO), "-o", str(rrd)],
                   check=True, capture_output=True)
    rows = read_recording(rrd).rows
    n_frames = 6  # /tf: one row per transform (4 frames + 2 camera optical frames)
    for topic, n in counts.items():
        assert rows[topic] == (n * n_frames if topic == C.TOPIC_TF else n), topic


def test_channels_declare_qos_and_type_hash_and_a_real_epoch(recorded_logs):
    with (recorded_logs / DEMO).open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        meta = next(m.metadata for m in reader.iter_metadata() if m.name == C.METADATA_NAME)
    for ch in summary.channels.values():
        qos = YAML(typ="safe").load(ch.metadata["offered_qos_profiles"])
        assert qos[0]["reliability"] == "reliable" and qos[0]["durability"] == "volatile"
        assert ch.metadata["topic_type_hash"] == type_hash(SC.TOPIC_TYPES[ch.topic])
    start = int(meta["start_time_ns"])
    assert start == start_time_ns(0) == EPOCH_NS  # 2026-01-01T00:00:00Z, seed 0
    assert summary.statistics.message_start_time == start
    assert start_time_ns(1) - start_time_ns(0) == 3600 * 10**9

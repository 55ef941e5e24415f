"""Shared fixtures: one full default demonstration (seed 0), decoded once."""

from __future__ import annotations

import collections
import io
import json

import pytest

from sas_pipe.constants import METADATA_NAME
from sas_pipe.logs import LogWriter
from sas_pipe.record.config import RecordConfig
from sas_pipe.robot.spangle.mcap_log import record_demo
from sas_pipe.robot.spangle.testing.messages import make_reader


class DecodedLog:
    """A log read back with the mcap reader and mcap-ros2-support's decoder (independent of
    sas_pipe.logs); message times relative to the recording's start (`start_ns`, metadata)."""

    def __init__(self, data: bytes):
        self.data = data
        with io.BytesIO(data) as f:
            reader = make_reader(f)
            self.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        self.start_ns = int(self.meta["start_time_ns"])
        self.messages = collections.defaultdict(list)   # topic -> [(ns since start, msg)]
        with io.BytesIO(data) as f:
            reader = make_reader(f)
            for _schema, channel, message, msg in reader.iter_decoded_messages():
                self.messages[channel.topic].append((message.log_time - self.start_ns, msg))
        with io.BytesIO(data) as f:
            reader = make_reader(f)
            self.attachments = {a.name: a for a in reader.iter_attachments()}

    @property
    def meta(self) -> dict[str, str]:
        return self.metadata[METADATA_NAME]

    @property
    def segments(self) -> list[list]:
        return json.loads(self.meta["segments"])


def record_bytes(seed: int, cfg: RecordConfig) -> tuple[bytes, object]:
    buf = io.BytesIO()
    writer = LogWriter(buf)
    ep = record_demo(writer, seed, cfg)
    writer.finish()
    return buf.getvalue(), ep


@pytest.fixture(scope="session")
def full_log(recorded_logs) -> DecodedLog:
    """Seed 0 at the defaults, as the batch stage wrote it (tests/conftest.py records it once
    for the whole suite); test_log.py checks an in-process recording repeats it byte for byte."""
    return DecodedLog((recorded_logs / "demo-000000.mcap").read_bytes())

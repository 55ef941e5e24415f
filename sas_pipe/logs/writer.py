"""Writing a log: MCAP as rosbag2 writes it, messages packed by the typestore's serializers.

A `LogWriter` is the one writer of every log the project makes (record's demonstrations,
evaluate's rollouts). Each channel carries what rosbag2's MCAP storage plugin writes (Jazzy):
the schema as ros2msg text, `offered_qos_profiles` and `topic_type_hash` in the channel's
metadata. Message times are on a real epoch: the recording's start time (`start_time_ns`, a
function of the seed, so a seed still gives the same bytes) plus the simulation time; header
stamps carry the same clock. The start is written into the metadata record (`start_time_ns`),
and readers give times relative to it (`sas_pipe.logs.reader`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import IO, Any

import mcap
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from sas_pipe import __version__
from sas_pipe import constants as C
from sas_pipe.logs.types import build, msgdef, qos_yaml, type_hash, typestore

# 2026-01-01T00:00:00Z: the recording of seed s starts s hours later (deterministic per seed,
# and far from 1970, so viewers show a plausible date).
EPOCH_NS = 1_767_225_600 * 1_000_000_000
SEED_SPACING_NS = 3600 * 1_000_000_000
START_TIME_KEY = "start_time_ns"


def start_time_ns(seed: int) -> int:
    """The wall-clock start of the recording of `seed` (ns since the Unix epoch)."""
    return EPOCH_NS + int(seed) * SEED_SPACING_NS


def log_time_ns(start_ns: int, t_s: float) -> int:
    """Log time of simulation time `t_s`."""
    return start_ns + round(t_s * 1e9)


def stamp(start_ns: int, t_s: float) -> dict[str, int]:
    """A builtin_interfaces/Time on the log's clock."""
    ns = log_time_ns(start_ns, t_s)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def make_mcap_writer(stream: IO[bytes]) -> McapWriter:
    """An MCAP writer (ros2 profile, zstd chunks, chunk CRCs) on an open binary stream."""
    writer = McapWriter(stream, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
    writer.start(profile="ros2", library=f"sas-pipe {__version__} (mcap {mcap.__version__})")
    return writer


class LogWriter:
    """Channels, messages, attachments and the metadata record of one log.

    output: an open binary stream (an MCAP file is started on it and `finish()` ends it) or an
    object with the mcap Writer's methods (register_schema, register_channel, add_message, ...;
    evaluate's in-memory capture). `start(start_ns)` is called once before the first message.
    topic_types: topic -> ROS 2 type of every channel, registered in this order; given here or
    by one `declare` before anything is written (a robot's sink declares its own topics on a
    writer handed to it without them).
    """

    def __init__(self, output: Any, topic_types: Mapping[str, str] | None = None) -> None:
        self.raw = make_mcap_writer(output) if hasattr(output, "write") else output
        self.topic_types: dict[str, str] = {}
        self.start_ns: int | None = None
        self.sequence = 0
        self._store = typestore()
        self.channels: dict[str, int] = {}
        if topic_types is not None:
            self.declare(topic_types)

    @property
    def declared(self) -> bool:
        return bool(self.topic_types)

    def declare(self, topic_types: Mapping[str, str]) -> None:
        """Register the channels (topic -> ROS 2 type), once, before any message."""
        if self.topic_types:
            raise RuntimeError("LogWriter.declare: the channels are already declared")
        self.topic_types = dict(topic_types)
        schemas: dict[str, int] = {}
        for topic, msgtype in self.topic_types.items():
            if msgtype not in schemas:
                schemas[msgtype] = self.raw.register_schema(msgtype, "ros2msg",
                                                            msgdef(msgtype).encode())
            self.channels[topic] = self.raw.register_channel(
                topic=topic, message_encoding="cdr", schema_id=schemas[msgtype],
                metadata={"offered_qos_profiles": qos_yaml(topic),
                          "topic_type_hash": type_hash(msgtype)})

    def start(self, start_ns: int) -> None:
        self.start_ns = int(start_ns)

    def time_ns(self, t_s: float) -> int:
        if self.start_ns is None:
            raise RuntimeError("LogWriter.start(start_ns) was not called")
        return log_time_ns(self.start_ns, t_s)

    def stamp(self, t_s: float) -> dict[str, int]:
        return stamp(self.time_ns(0.0), t_s)

    def write(self, topic: str, message: Any, t_s: float) -> None:
        """Serialize `message` (a dict shaped like the topic's type, or a typestore message)
        and write it at simulation time `t_s`."""
        msgtype = self.topic_types[topic]
        data = self._store.serialize_cdr(build(msgtype, message), msgtype)
        t_ns = self.time_ns(t_s)
        self.raw.add_message(channel_id=self.channels[topic], log_time=t_ns, data=bytes(data),
                             publish_time=t_ns, sequence=self.sequence)
        self.sequence += 1

    def attach(self, name: str, media_type: str, data: bytes, t_s: float = 0.0) -> None:
        t_ns = self.time_ns(t_s)
        self.raw.add_attachment(t_ns, t_ns, name, media_type, data)

    def write_metadata(self, fields: Mapping[str, str]) -> None:
        """The sas_pipe metadata record (written once per log), with the recording's start."""
        record = {k: str(v) for k, v in fields.items()}
        record[START_TIME_KEY] = str(self.time_ns(0.0))
        self.raw.add_metadata(C.METADATA_NAME, record)

    def finish(self) -> None:
        self.raw.finish()

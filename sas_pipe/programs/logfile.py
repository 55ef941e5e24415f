"""Streaming one log as control steps: open, check the channels, replay in time order.

The log is opened with `sas_pipe.logs.open_log` (a bare .mcap or a rosbag2 bag). Only the
channels the programs read are decoded, one message at a time, so a log's camera frames are
never all in memory. Every failure of the log itself (truncated, corrupt, missing or mistyped
channel) becomes an InputFileError naming the log and, where there is one, the channel.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

from sas_pipe.errors import InputFileError
from sas_pipe.logs import open_log
from sas_pipe.programs.program import ROLE_TYPES


@dataclass(frozen=True)
class LogInfo:
    """Step count (messages on the clock topic), the sas_pipe metadata, the id (the log's name)."""

    path: Path
    n_steps: int
    metadata: dict[str, str]
    demo_id: str


class LogStream:
    """An open log checked against `inputs` (topic -> role); iterate with `messages()`, then
    `close()` (or use it as a context manager)."""

    def __init__(self, path: Path, inputs: Mapping[str, str], clock_topic: str) -> None:
        self.path, self.inputs, self.clock_topic = Path(path), dict(inputs), clock_topic
        self.log = open_log(self.path)
        try:
            for topic, role in self.inputs.items():
                got = self.log.topics.get(topic)
                if got is None:
                    raise InputFileError(self.path, f"channel {topic} ({role}) is missing; the "
                                         "log has " + (", ".join(sorted(self.log.topics))
                                                       or "no channels"))
                if got != ROLE_TYPES[role]:
                    raise InputFileError(self.path, f"channel {topic} has schema {got!r}, "
                                         f"expected {ROLE_TYPES[role]!r} for the {role} input")
                if not self.log.counts.get(topic):
                    # Every row would read as "no reading" (null), which looks like a blob
                    # out of view or an idle motor, not like a sensor that never logged.
                    raise InputFileError(self.path, f"channel {topic} ({role}) has no messages")
        except InputFileError:
            self.log.close()
            raise
        self.info = LogInfo(self.path, int(self.log.counts.get(clock_topic, 0)),
                            dict(self.log.metadata), self.log.demo_id)

    def messages(self) -> Iterator[tuple[str, int, Any]]:
        """(topic, ns since the log's start, decoded message) in time order, input topics only."""
        return self.log.messages(list(self.inputs))

    def close(self) -> None:
        self.log.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

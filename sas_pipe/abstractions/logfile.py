"""Streaming one MCAP log as control steps: open, check the channels, replay in log-time order.

Only the channels the programs read are decoded, one message at a time, so a log's camera
frames are never all in memory. Every failure of the file itself (truncated, corrupt, missing or
mistyped channel) becomes an InputFileError naming the file and, where there is one, the channel.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from sas_pipe.abstractions.program import ROLE_TYPES
from sas_pipe.constants import METADATA_NAME
from sas_pipe.errors import InputFileError
from sas_pipe.rosmsgs import make_reader


@dataclass(frozen=True)
class LogInfo:
    """What the summary says: step count (messages on the clock topic) and the sas_pipe metadata."""

    path: Path
    n_steps: int
    metadata: dict[str, str]

    @property
    def demo_id(self) -> str:
        return self.metadata.get("demo_id") or self.path.stem


def _broken(path: Path, exc: BaseException) -> InputFileError:
    detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return InputFileError(path, f"not a readable MCAP log ({type(exc).__name__}: {detail}); "
                          "it may be truncated or corrupt: record it again")


class LogStream:
    """An open log checked against `inputs` (topic -> role); iterate with `messages()`."""

    def __init__(self, path: Path, stream: IO[bytes], inputs: Mapping[str, str],
                 clock_topic: str) -> None:
        self.path, self.inputs, self.clock_topic = path, dict(inputs), clock_topic
        try:
            self._reader = make_reader(stream)
            summary = self._reader.get_summary()
            metadata = self._metadata()
        except Exception as exc:  # noqa: BLE001  (mcap raises many types for a damaged file)
            raise _broken(path, exc) from None
        if summary is None:
            raise InputFileError(path, "MCAP log has no summary section (it was not closed "
                                 "properly); run `mcap recover` on it or record it again")
        by_topic = {ch.topic: ch for ch in summary.channels.values()}
        for topic, role in self.inputs.items():
            ch = by_topic.get(topic)
            if ch is None:
                raise InputFileError(path, f"channel {topic} ({role}) is missing; the log has "
                                     f"{', '.join(sorted(by_topic)) or 'no channels'}")
            schema = summary.schemas.get(ch.schema_id)
            got = schema.name if schema is not None else "no schema"
            if got != ROLE_TYPES[role]:
                raise InputFileError(path, f"channel {topic} has schema {got!r}, expected "
                                     f"{ROLE_TYPES[role]!r} for the {role} input")
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        n_steps = counts.get(by_topic[clock_topic].id, 0)
        self.info = LogInfo(path, int(n_steps), metadata)

    def _metadata(self) -> dict[str, str]:
        for record in self._reader.iter_metadata():
            if record.name == METADATA_NAME:
                return dict(record.metadata)
        return {}

    def messages(self, file_order: bool = False) -> Iterator[tuple[str, int, Any]]:
        """(topic, log_time_ns, decoded message) in log-time order, for the input topics only.

        file_order=True reads in file order, skipping the reader's time-ordering heap (a
        recorder writes in time order, so this is usually the same order, and faster); it
        raises OutOfOrder at the first message older than the one before it.
        """
        it = self._reader.iter_decoded_messages(topics=list(self.inputs),
                                                log_time_order=not file_order)
        last = -1
        while True:
            try:
                _, channel, message, decoded = next(it)
            except StopIteration:
                return
            except Exception as exc:  # noqa: BLE001  (damaged chunk, bad CRC, undecodable CDR)
                raise _broken(self.path, exc) from None
            if message.log_time < last:
                raise OutOfOrder(self.path)
            last = message.log_time
            yield channel.topic, message.log_time, decoded


class OutOfOrder(Exception):
    """Messages in the file are not in log-time order (read it again time-ordered)."""


def log_summary(path: Path, inputs: Mapping[str, str], clock_topic: str) -> LogInfo:
    """Open, check and summarise a log without reading its messages."""
    try:
        with path.open("rb") as f:
            return LogStream(path, f, inputs, clock_topic).info
    except OSError as exc:
        raise InputFileError(path, f"cannot open the log ({exc.strerror or exc})") from None


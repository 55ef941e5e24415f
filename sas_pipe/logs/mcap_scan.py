"""Reading an MCAP file in full when its summary does not index all of it.

rosbags' reader (`sas_pipe.logs.reader`) finds messages through the summary section: the
chunk indexes, and each chunk's message indexes, which say which channels a chunk holds (a
chunk without them is skipped as if empty); and mcap's reader finds metadata and attachments
through their indexes in the summary (none indexed: none found). The MCAP format makes every
index optional (`mcap.writer.Writer(index_types=..., use_statistics=False)`), a recorder that
was killed writes no summary at all, and a file without chunk indexes need not be in time
order. So the summary is used only where it indexes the file fully, and read past otherwise:

- `messages_indexed(summary)`: whether rosbags' indexed read gives every message (a summary
  with statistics, the channels and schemas, a chunk index per chunk and the message indexes
  of each chunk). Otherwise `ScannedMcap` reads the file front to back: channels and counts in
  one pass, the messages in another, in log-time order (where the file is not in log-time
  order, the topics asked for are read whole and sorted).
- `metadata_records(path)`, `attachment_records(path)`: through the summary's indexes where the
  statistics say they are all there, else by walking the records outside the chunks (the
  format keeps metadata and attachments out of chunks), which reads only their headers.
"""

from __future__ import annotations

import io
import struct
from collections import Counter
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.summary import Summary

MAGIC_SIZE = 8
RECORD_HEAD = struct.Struct("<BQ")  # opcode, length of the record's body


def read_header_and_summary(path: Path) -> tuple[Header | None, Summary | None | bool]:
    """The file's header record (its profile; None if it has no readable one) and summary
    section (None if it has none, False if it cannot be read: a damaged or missing footer)."""
    try:
        with path.open("rb") as f:
            header = make_reader(f).get_header()
    except Exception:  # noqa: BLE001  (mcap raises many types for what is not an MCAP file)
        return None, False
    try:
        with path.open("rb") as f:
            return header, make_reader(f).get_summary()
    except Exception:  # noqa: BLE001
        return header, False


def messages_indexed(summary: Summary | None) -> bool:
    """The summary indexes every message (so rosbags' seeking read gives them all, in time
    order): statistics, every channel and schema, a chunk index per chunk (at least one), each
    with its message indexes. An unchunked file has no index to seek by: False."""
    if summary is None or summary.statistics is None:
        return False
    stats = summary.statistics
    return (stats.chunk_count > 0 and len(summary.chunk_indexes) == stats.chunk_count
            and all(ci.message_index_offsets for ci in summary.chunk_indexes)
            and len(summary.channels) == stats.channel_count
            and len(summary.schemas) == stats.schema_count)


def _walk(f: BinaryIO, opcode: Opcode) -> Iterator[bytes]:
    """The bodies of the records with `opcode` outside the chunks, from the data section's
    start to its end (DataEnd) or the footer; McapError if the file ends before either."""
    f.seek(MAGIC_SIZE)
    while True:
        head = f.read(RECORD_HEAD.size)
        if len(head) < RECORD_HEAD.size:
            raise McapError(f"the data section ends at byte {f.tell()} without a DataEnd "
                            "or Footer record (truncated)")
        op, length = RECORD_HEAD.unpack(head)
        if op in (Opcode.DATA_END, Opcode.FOOTER):
            return
        if op == opcode:
            body = f.read(length)
            if len(body) < length:
                raise McapError(f"record at byte {f.tell() - len(body)} is truncated")
            yield body
        else:
            f.seek(length, io.SEEK_CUR)


def _indexed_records(path: Path, kind: str) -> list[Metadata] | list[Attachment] | None:
    """The records through the summary's indexes, or None if the summary does not say that
    it indexes all of them (no summary, no statistics, or fewer indexes than records)."""
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            return None
        if kind == "metadata":
            if len(summary.metadata_indexes) != summary.statistics.metadata_count:
                return None
            return list(reader.iter_metadata())
        if len(summary.attachment_indexes) != summary.statistics.attachment_count:
            return None
        return list(reader.iter_attachments())


def _records(path: Path, kind: str, record: type, opcode: int) -> list:
    """Every `kind` record of an MCAP file, in file order: from the summary's index where it
    lists them all, else by walking the file."""
    found = _indexed_records(path, kind)
    if found is not None:
        return found
    with path.open("rb") as f:
        return [record.read(ReadDataStream(io.BytesIO(body))) for body in _walk(f, opcode)]


def metadata_records(path: Path) -> list[Metadata]:
    """Every metadata record of an MCAP file, in file order."""
    return _records(path, "metadata", Metadata, Opcode.METADATA)


def attachment_records(path: Path) -> list[Attachment]:
    """Every attachment record of an MCAP file, in file order."""
    return _records(path, "attachment", Attachment, Opcode.ATTACHMENT)


class ScannedMcap:
    """An MCAP file read front to back, without its summary (the chunks' CRCs checked).

    topics: topic -> schema name (the ROS 2 type); encodings: topic -> message encoding;
    msgdefs: topic -> the schema's text; counts: topic -> messages; start_time: the earliest log time (ns; None without messages).
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        per_channel: Counter[int] = Counter()
        self.start_time: int | None = None
        self.in_order = True
        last = None
        for record in self._records():
            if isinstance(record, Message):
                if record.channel_id not in self._channels:
                    raise McapError(f"a message on channel {record.channel_id} before that "
                                    "channel's record")
                per_channel[record.channel_id] += 1
                t = record.log_time
                if last is not None and t < last:
                    self.in_order = False
                last = t if last is None else max(last, t)
                self.start_time = t if self.start_time is None else min(self.start_time, t)
            elif isinstance(record, Schema):
                schemas.setdefault(record.id, record)
            elif isinstance(record, Channel):  # the summary repeats them: the first counts
                self._channels.setdefault(record.id, record)
        self.topics: dict[str, str] = {}
        self.encodings: dict[str, str] = {}
        self.msgdefs: dict[str, str] = {}   # topic -> its schema record's text (ros2msg)
        self.counts: Counter[str] = Counter()
        for cid, ch in self._channels.items():
            schema = schemas.get(ch.schema_id)
            self.topics.setdefault(ch.topic, schema.name if schema else "")
            if schema is not None:
                self.msgdefs.setdefault(ch.topic, schema.data.decode("utf-8", "replace"))
            self.encodings.setdefault(ch.topic, ch.message_encoding)
            self.counts[ch.topic] += per_channel[cid]
        self.message_count = sum(per_channel.values())

    def _records(self) -> Iterator[object]:
        with self.path.open("rb") as f:
            yield from StreamReader(f, validate_crcs=True).records

    def messages(self, topics: Iterable[str], start: int | None = None,
                 stop: int | None = None) -> Iterator[tuple[str, int, bytes]]:
        """(topic, log time in ns, raw message) of `topics` in log-time order (file order among
        equal times), start <= time < stop."""
        wanted = {cid: ch.topic for cid, ch in self._channels.items() if ch.topic in set(topics)}
        lo = -1 if start is None else start
        hi = 2**64 if stop is None else stop

        def chosen() -> Iterator[tuple[str, int, bytes]]:
            for record in self._records():
                if (isinstance(record, Message) and record.channel_id in wanted
                        and lo <= record.log_time < hi):
                    yield wanted[record.channel_id], record.log_time, record.data

        if self.in_order:
            yield from chosen()
        else:  # sorted() is stable: equal times keep their file order
            yield from sorted(chosen(), key=lambda m: m[1])

"""Rewrite an MCAP log with the mcap library's own Writer in every layout the format allows:
chunked or not, each compression, with or without a summary, each index kind left out, the
messages in another order. Every variant holds the same records as the source (schemas,
channels, messages, attachments, metadata), so a reader that reads it in full gets the same
demonstration."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

ALL = IndexType.ALL
NO_SUMMARY = {"repeat_schemas": False, "repeat_channels": False, "use_statistics": False,
              "index_types": IndexType.NONE, "use_summary_offsets": False}


@dataclass(frozen=True)
class Variant:
    """One layout: keyword arguments of mcap's Writer, plus the order of the messages
    ("file": the source's; "topic": all of one topic, then the next, so log times go back
    and forth through the file)."""

    name: str
    writer: dict[str, Any] = field(default_factory=dict)
    order: str = "file"


SMALL_CHUNKS = 16 * 1024  # several chunks for a small log (the default is 1 MiB)

VARIANTS = [
    Variant("zstd", {"compression": CompressionType.ZSTD}),
    Variant("lz4", {"compression": CompressionType.LZ4}),
    Variant("uncompressed", {"compression": CompressionType.NONE}),
    Variant("small-chunks", {"chunk_size": SMALL_CHUNKS}),
    Variant("no-message-index", {"chunk_size": SMALL_CHUNKS,
                                 "index_types": ALL & ~IndexType.MESSAGE}),
    Variant("no-chunk-index", {"chunk_size": SMALL_CHUNKS,
                               "index_types": ALL & ~IndexType.CHUNK}),
    Variant("no-metadata-index", {"index_types": ALL & ~IndexType.METADATA}),
    Variant("no-attachment-index", {"index_types": ALL & ~IndexType.ATTACHMENT}),
    Variant("no-statistics", {"chunk_size": SMALL_CHUNKS, "use_statistics": False}),
    # the two files: chunk indexes only, no statistics; a summary without indexes
    Variant("chunk-index-only-lz4", {"chunk_size": SMALL_CHUNKS, "use_statistics": False,
                                     "index_types": IndexType.CHUNK,
                                     "compression": CompressionType.LZ4}),
    Variant("index-none", {"index_types": IndexType.NONE}),
    Variant("no-channels-in-summary", {"repeat_channels": False, "repeat_schemas": False,
                                       "use_statistics": False,
                                       "index_types": IndexType.CHUNK}),
    Variant("no-summary", {"chunk_size": SMALL_CHUNKS, **NO_SUMMARY}),
    Variant("no-summary-uncompressed", {"compression": CompressionType.NONE, **NO_SUMMARY}),
    Variant("unchunked", {"use_chunking": False}),
    Variant("unchunked-no-summary", {"use_chunking": False, **NO_SUMMARY}),
    Variant("by-topic-unchunked", {"use_chunking": False}, order="topic"),
    Variant("by-topic-no-message-index", {"chunk_size": SMALL_CHUNKS,
                                          "index_types": IndexType.CHUNK}, order="topic"),
    Variant("by-topic-no-summary", {"chunk_size": SMALL_CHUNKS, **NO_SUMMARY}, order="topic"),
]


def read_records(src: Path) -> tuple[Header, list[Any]]:
    """The header and the data records of `src` in file order (chunks opened; the schemas
    and channels the summary repeats left out)."""
    header, out, seen = None, [], set()
    with src.open("rb") as f:
        for record in StreamReader(f, validate_crcs=True).records:
            if isinstance(record, Header):
                header = record
            elif isinstance(record, Schema | Channel):
                if (type(record), record.id) not in seen:
                    seen.add((type(record), record.id))
                    out.append(record)
            elif isinstance(record, Message | Attachment | Metadata):
                out.append(record)
    assert header is not None, src
    return header, out


def rewrite(src: Path, dest: Path, variant: Variant = Variant("zstd"), *,
            rename: dict[str, str] | None = None, profile: str | None = None,
            encodings: dict[str, str] | None = None, drop: Iterable[str] = ()) -> Path:
    """`src`'s records into `dest` in `variant`'s layout; `rename` (old topic -> new),
    `profile` (instead of the header's), `encodings` (topic -> message encoding) and `drop`
    (topics left out, channel and messages; schemas, metadata and attachments kept) make
    the files a log from elsewhere might be."""
    header, records = read_records(src)
    dropped = {r.id for r in records if isinstance(r, Channel) and r.topic in set(drop)}
    records = [r for r in records if not (isinstance(r, Channel) and r.id in dropped)
               and not (isinstance(r, Message) and r.channel_id in dropped)]
    rename, encodings = rename or {}, encodings or {}
    if variant.order == "topic":
        channels = [r.id for r in records if isinstance(r, Channel)]
        messages = [r for r in records if isinstance(r, Message)]
        defs = [r for r in records if isinstance(r, Schema | Channel)]
        rest = [r for r in records if isinstance(r, Attachment | Metadata)]
        records = [*defs, *(m for cid in reversed(channels) for m in messages
                            if m.channel_id == cid), *rest]
    schema_ids: dict[int, int] = {0: 0}
    channel_ids: dict[int, int] = {}
    with dest.open("wb") as f:
        writer = Writer(f, **variant.writer)
        writer.start(profile=header.profile if profile is None else profile,
                     library=f"{header.library} (rewritten)")
        for r in records:
            if isinstance(r, Schema):
                schema_ids[r.id] = writer.register_schema(r.name, r.encoding, r.data)
            elif isinstance(r, Channel):
                channel_ids[r.id] = writer.register_channel(
                    rename.get(r.topic, r.topic), encodings.get(r.topic, r.message_encoding),
                    schema_ids[r.schema_id], dict(r.metadata))
            elif isinstance(r, Message):
                writer.add_message(channel_ids[r.channel_id], r.log_time, r.data,
                                   r.publish_time, r.sequence)
            elif isinstance(r, Attachment):
                writer.add_attachment(r.create_time, r.log_time, r.name, r.media_type, r.data)
            elif isinstance(r, Metadata):
                writer.add_metadata(r.name, dict(r.metadata))
        writer.finish()
    return dest


def describe(path: Path) -> dict[str, Any]:
    """What a file's layout holds, read with mcap's own readers: its chunks and their
    compressions, the summary and which indexes it has, whether the messages are in log-time
    order in the file."""
    from mcap.reader import make_reader
    from mcap.records import Chunk

    chunks, unchunked, times = [], 0, []
    with path.open("rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                chunks.append(record.compression)
            elif isinstance(record, Message):
                unchunked += 1
    with path.open("rb") as f:
        times = [r.log_time for r in StreamReader(f).records if isinstance(r, Message)]
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    out = {"chunks": len(chunks), "compressions": set(chunks), "unchunked_messages": unchunked,
           "in_order": times == sorted(times), "summary": summary is not None}
    if summary is not None:
        out.update(statistics=summary.statistics is not None,
                   channels=len(summary.channels), chunk_indexes=len(summary.chunk_indexes),
                   message_indexes=sum(bool(c.message_index_offsets)
                                       for c in summary.chunk_indexes),
                   metadata_indexes=len(summary.metadata_indexes),
                   attachment_indexes=len(summary.attachment_indexes))
    return out

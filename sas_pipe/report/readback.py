"""Read a saved recording back with Rerun's own reader (to check it, in tests and benchmarks)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class RecordingContents:
    """rows: {entity path: rows on timelines}; static: {entity path: static rows};
    components: {entity path: component names}; blueprints: blueprint stores in the file."""

    rows: dict[str, int]
    static: dict[str, int]
    components: dict[str, set[str]]
    timelines: dict[str, set[str]]
    blueprints: int
    application_id: str


def read_recording(path: str | Path) -> RecordingContents:
    from rerun.chunk import RrdReader

    reader = RrdReader(Path(path))
    recordings = reader.recordings()
    if not recordings:
        raise ValueError(f"{path}: no recording store in this file")
    rows: Counter[str] = Counter()
    static: Counter[str] = Counter()
    components: dict[str, set[str]] = {}
    timelines: dict[str, set[str]] = {}
    for chunk in reader.stream(store=recordings[0]):
        entity = chunk.entity_path
        (static if chunk.is_static else rows)[entity] += chunk.num_rows
        batch = chunk.to_record_batch()
        names = set(batch.schema.names) - set(chunk.timeline_names)
        components.setdefault(entity, set()).update(names)
        timelines.setdefault(entity, set()).update(chunk.timeline_names)
    return RecordingContents(dict(rows), dict(static), components, timelines,
                             len(reader.blueprints()), recordings[0].application_id)

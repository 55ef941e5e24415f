"""Read a saved recording back with Rerun's own reader (to check it, in tests and benchmarks)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
from rerun.chunk import RrdReader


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


def component_values(path: str | Path, entity: str, component: str, *, static: bool = False,
                     timeline: str | None = "sim_time") -> list:
    """The values of one component of one entity, one entry per row, in `timeline` order
    (rows without that timeline are left out; static rows when `static`)."""

    rows: list[tuple[object, object]] = []
    for chunk in RrdReader(Path(path)).stream():
        if chunk.entity_path != entity or chunk.is_static != static:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        values = batch.column(component).to_pylist()
        if static or timeline is None:
            rows += [(0, v) for v in values]
        elif timeline in batch.schema.names:
            # durations as integer nanoseconds (datetime.timedelta cannot hold them exactly)
            times = batch.column(timeline).cast(pa.int64()).to_pylist()
            rows += list(zip(times, values))
    rows.sort(key=lambda r: r[0])
    return [v for _, v in rows]


def blueprint_views(path: str | Path) -> list[tuple[str, str, str]]:
    """The views of the file's blueprint: (kind, e.g. "2D" or "TimeSeries", name, origin)."""

    reader = RrdReader(Path(path))
    views = []
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            cols = {n.split(":")[-1]: n for n in batch.schema.names
                    if n.startswith("ViewBlueprint:")}
            if {"class_identifier", "display_name", "space_origin"} <= set(cols):
                for kind, name, origin in zip(*(batch.column(cols[k]).to_pylist() for k in
                                                 ("class_identifier", "display_name",
                                                  "space_origin"))):
                    views.append((kind[0], name[0], origin[0]))
    return views

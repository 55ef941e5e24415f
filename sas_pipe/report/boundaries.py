"""Detected against recorded segment boundaries (report with segments="auto").

`read_boundaries(tables, segments)` pairs, for every demonstration of segments.parquet
(`sas-pipe segment`), its detected segments with the recorded ones its feature table carries
(the `segment` / `segment_index` labels, where the recorder wrote them). The recording draws the
shown demonstration's two sets on the timeline (recording.py), figures.boundaries_figure
every demonstration's in one figure (segments.png).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.errors import InputFileError


@dataclass(frozen=True)
class Span:
    name: str
    start: int      # first step
    end: int        # last step (inclusive)


@dataclass(frozen=True)
class DemoBoundaries:
    """One demonstration: its recorded segments (empty when its table has no labels) and
    its detected ones, each in step order; t_s: the time (s) of each step (index = step -
    first step), for the timeline."""

    demo_id: str
    first_step: int
    t_s: np.ndarray
    recorded: tuple[Span, ...]
    detected: tuple[Span, ...]

    @property
    def recorded_starts(self) -> list[int]:
        return [s.start for s in self.recorded[1:]]

    @property
    def detected_starts(self) -> list[int]:
        return [s.start for s in self.detected[1:]]


def _spans(steps: np.ndarray, names: np.ndarray) -> tuple[Span, ...]:
    cut = np.flatnonzero(names[1:] != names[:-1]) + 1
    starts = np.concatenate([[0], cut])
    ends = np.concatenate([cut - 1, [len(steps) - 1]])
    return tuple(Span(str(names[a]), int(steps[a]), int(steps[b])) for a, b in zip(starts, ends))


def read_boundaries(tables: list[Path], segments: pl.DataFrame) -> list[DemoBoundaries]:
    """Every table's demonstration with its detected segments (in table order); a table whose
    demonstration segments.parquet does not hold is left out (segment failed on it)."""
    out = []
    for path in tables:
        try:
            cols = pl.read_parquet_schema(path)
            want = ["demo_id", "step", "t"] + (["segment"] if "segment" in cols else [])
            df = pl.read_parquet(path, columns=want).sort("step")
        except (OSError, ValueError, pl.exceptions.PolarsError) as exc:
            raise InputFileError(path, f"cannot read this feature table ({exc})") from None
        if df.height == 0:
            continue
        demo = str(df["demo_id"][0])
        mine = segments.filter(pl.col("demo_id") == demo).sort("start_step")
        if mine.height == 0:
            continue
        steps = df["step"].to_numpy()
        # a table featurized from a log without the segment topic has the column, all null:
        # no recorded segments to score the detected ones against
        labelled = "segment" in df.columns and df["segment"].null_count() == 0
        recorded = _spans(steps, df["segment"].to_numpy()) if labelled else ()
        detected = tuple(Span(r["skill"], int(r["start_step"]), int(r["end_step"]))
                         for r in mine.iter_rows(named=True))
        out.append(DemoBoundaries(demo, int(steps[0]), df["t"].to_numpy().astype(np.float64),
                                  recorded, detected))
    return out

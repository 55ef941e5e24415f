"""The feature table on disk: Parquet with the declared ranges in its key-value metadata."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import polars as pl

from sas_pipe.constants import KEY_COLUMNS, RANGES_METADATA_KEY
from sas_pipe.errors import InputFileError
from sas_pipe.model.phases import PhaseLevel
from sas_pipe.programs.program import Range

PROVENANCE_METADATA_KEY = "sas_pipe.featurize"  # log name/size, step count, topics, version

KEY_SCHEMA: dict[str, Any] = {"demo_id": pl.String, "step": pl.Int64, "t": pl.Float64,
                              "segment": pl.String, "segment_index": pl.Int32,
                              "phase": pl.String, "phase_index": pl.Int32}
assert tuple(KEY_SCHEMA) == KEY_COLUMNS


def build_frame(columns: Mapping[str, list[Any]], feature_columns: Sequence[str]) -> pl.DataFrame:
    """Column lists -> a DataFrame with the table's dtypes (features float64, None -> null)."""
    schema = dict(KEY_SCHEMA)
    schema.update({c: pl.Float64 for c in feature_columns})
    return pl.DataFrame({c: columns[c] for c in schema}, schema=schema)


def write_table(frame: pl.DataFrame, path: Path, ranges: Mapping[str, Range],
                provenance: Mapping[str, Any]) -> None:
    """Write `frame` to `path` (the caller makes it atomic) with ranges and provenance metadata.

    With a CRC on every data page (pyarrow's writer: polars' writes none), so that a flipped
    float in a page is an error when select reads it (`artifacts.features.read_rows`), not a
    wrong number in a fit."""
    import pyarrow.parquet as pq

    metadata = {RANGES_METADATA_KEY: json.dumps({c: list(r) for c, r in ranges.items()}),
                PROVENANCE_METADATA_KEY: json.dumps(dict(provenance), sort_keys=True)}
    table = frame.to_arrow()
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
    pq.write_table(table, path, compression="zstd", write_statistics=True,
                   write_page_checksum=True)


def read_metadata(path: Path) -> dict[str, str]:
    """The table's key-value metadata (empty if the file is not a readable Parquet file)."""
    try:
        return dict(pl.read_parquet_metadata(path))
    except Exception:  # noqa: BLE001  (a damaged or foreign file is simply not complete)
        return {}


def read_topics(path: Path) -> dict[str, str] | None:
    """The topic config (role -> topic) featurize made the table with, from its provenance
    metadata; None for a table that does not record one (not written by featurize)."""
    try:
        topics = json.loads(read_metadata(path).get(PROVENANCE_METADATA_KEY, "{}")).get("topics")
    except (ValueError, AttributeError):   # damaged or foreign metadata: none recorded
        return None
    return dict(topics) if isinstance(topics, dict) else None


def n_rows(path: Path) -> int | None:
    """Row count from the file's footer (None if it is not a readable Parquet file)."""
    try:
        return int(pl.scan_parquet(path).select(pl.len()).collect().item())
    except Exception:  # noqa: BLE001  (unreadable means not complete)
        return None


def with_phase_skills(df: pl.DataFrame, level: PhaseLevel, path: Path) -> pl.DataFrame:
    """A table's rows with the phase level's skills as their segments (`--segments phases`):
    each phase's rows labelled by the skill it is part of (`segment`), indexed by its first
    phase (`segment_index`); the phase columns stay. One line naming the table (`path`) when
    a row has no phase label or its phase is in no skill of the level."""
    if "phase" not in df.columns or df["phase"].null_count():
        raise InputFileError(path, "has rows without phase labels (featurized from logs "
                             "recorded before them, or another robot's); use --segments "
                             "recorded or auto")
    try:
        skill = {p: level.skill_of(p) for p in df["phase"].unique().to_list()}
    except ValueError as exc:
        raise InputFileError(path, f"{exc}: select again over these tables") from None
    return df.with_columns(
        segment=pl.col("phase").replace_strict(skill, return_dtype=pl.String),
        segment_index=pl.col("phase").replace_strict({p: level.index(s)
                                                      for p, s in skill.items()},
                                                     return_dtype=pl.Int32))

"""Relabel feature tables with the detected segments (`--segments auto`).

`apply(table, segments)` rewrites a feature table's `segment` and `segment_index` columns from
segments.parquet: every step of the demonstration gets the `skill` of the detected segment that
contains it, and segment_index = the skill's place in the merged chain (skill-00 -> 0, so the
index orders skills the same way in every demonstration).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.digests import file_digest
from sas_pipe.errors import InputFileError, RunDirError
from sas_pipe.model.config import SEGMENT_SOURCES  # noqa: F401  (re-exported for evaluate, report)

SEGMENTS_PATH = Path("segmentation") / "segments.parquet"


def load_segments(run_dir: str | Path) -> pl.DataFrame:
    path = Path(run_dir) / SEGMENTS_PATH
    if not path.is_file():
        raise RunDirError(run_dir, f"no {SEGMENTS_PATH}", "run `sas-pipe segment RUN_DIR` first "
                          "(or use --segments recorded)")
    return pl.read_parquet(path)


def skill_index(skill: str) -> int:
    return int(skill.rsplit("-", 1)[-1])


def apply(table: pl.DataFrame, segments: pl.DataFrame) -> pl.DataFrame:
    """The table (one demonstration, any row order) with segment / segment_index replaced."""
    if table.height == 0:
        return table
    demo = table["demo_id"][0]
    mine = segments.filter(pl.col("demo_id") == demo).sort("start_step")
    if mine.height == 0:
        raise InputFileError(SEGMENTS_PATH, f"no detected segments for demonstration {demo!r}; "
                             "run `sas-pipe segment` again on these tables")
    starts = mine["start_step"].to_numpy()
    ends = mine["end_step"].to_numpy()
    steps = table["step"].to_numpy()
    k = np.searchsorted(starts, steps, side="right") - 1
    bad = (k < 0) | (steps > ends[np.clip(k, 0, None)])
    if bad.any():
        raise InputFileError(SEGMENTS_PATH, f"step {int(steps[bad][0])} of demonstration "
                             f"{demo!r} is in no detected segment")
    skills = mine["skill"].to_numpy()[k]
    index = np.array([skill_index(s) for s in skills], dtype=np.int32)
    return table.with_columns(pl.Series("segment", skills, dtype=pl.String),
                              pl.Series("segment_index", index, dtype=pl.Int32))


def check_selection_segments(run_dir: str | Path, segments: str, summary: dict) -> None:
    """The selection (its selection.json `summary`) must have been made on the same segments
    as a later stage is asked to use: its per-segment rows are named by them."""
    made = summary.get("config", {}).get("segments", "recorded")
    if made == "phases" and segments != "phases":
        raise RunDirError(run_dir, "the selection was made on the demonstrator's phases (its "
                          "phase level), which only `evaluate --chain --segments phases` and "
                          "`report --segments phases` read",
                          f"run `sas-pipe select {run_dir}` "
                          "(the recorded segments) or `--segments auto` first")
    if made != segments:
        raise RunDirError(run_dir, f"the selection was made on the {made} segments, not the "
                          f"{segments} ones", f"use --segments {made}, or run `sas-pipe select "
                          f"{run_dir} --segments {segments}` first")
    made_on = summary.get("inputs", {}).get("segments")
    path = Path(run_dir) / SEGMENTS_PATH
    if segments == "auto" and made_on is not None and (
            not path.is_file() or file_digest(path) != made_on):
        raise RunDirError(run_dir, f"{SEGMENTS_PATH} changed since the selection was made on it",
                          f"run `sas-pipe select {run_dir} --segments auto` again first")


def skill_of_recorded(tables: list[Path], segments: pl.DataFrame) -> dict[str, str]:
    """Each recorded segment (the tables' `segment` labels) -> the detected skill that holds
    most of its steps over all the tables (ties: the earlier skill). Only where the recorded
    labels exist (the simulator's own runs): evaluate's start states and goal tests are the
    recorded segments', so a detected skill is judged on the recorded segment it covers."""
    votes: dict[str, dict[str, int]] = {}
    for path in tables:
        try:
            df = pl.read_parquet(path, columns=["demo_id", "step", "segment"])
        except (OSError, ValueError, pl.exceptions.PolarsError) as exc:
            raise InputFileError(path, f"cannot read its recorded segment labels ({exc})"
                                 ) from None
        relabelled = apply(df.rename({"segment": "recorded"}).with_columns(
            pl.lit(0, dtype=pl.Int32).alias("segment_index"), pl.lit("").alias("segment")),
            segments)
        counts = relabelled.group_by("recorded", "segment").len()
        for rec, skill, n in counts.iter_rows():
            box = votes.setdefault(rec, {})
            box[skill] = box.get(skill, 0) + n
    return {rec: max(sorted(box), key=lambda s: (box[s], -skill_index(s)))
            for rec, box in votes.items()}

"""The evaluate stage's rollouts, for the recording: each fitted policy's executed path, and the
replayed demonstration's, per segment and held-out start state; and evaluate --chain's chained
episodes beside their demonstrations (segment "chain").

Read from RUN/evaluate/ (paths.parquet: the executed base and wrist-marker positions of every
rollout; evaluation.parquet: whether it reached the segment's goal). A run that was never
evaluated has none; that is not an error.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.artifacts.chain import chain_path, chain_paths_path
from sas_pipe.artifacts.evaluation import EVALUATE_DIR, EVALUATION_FILE, PATHS_FILE
from sas_pipe.errors import InputFileError

KEYS = ["demo_id", "segment", "role", "abstraction"]
# The order rollouts are drawn and listed in: the demonstration first, then best to worst.
ROLE_ORDER = ("replay", "chosen", "runner_up", "worst")


@dataclass(frozen=True)
class Rollout:
    """One rollout: base and wrist-marker positions (n x 3, world, m), one per control step."""

    demo_id: str
    segment: str
    role: str
    abstraction: str
    success: bool
    base_xyz: np.ndarray
    wrist_xyz: np.ndarray


def read_rollouts(run_dir: str | Path) -> list[Rollout]:
    """Every evaluated rollout of the run, ordered by segment order, demonstration and role."""
    eval_dir = Path(run_dir) / EVALUATE_DIR
    paths_file, table_file = eval_dir / PATHS_FILE, eval_dir / EVALUATION_FILE
    if not (paths_file.exists() and table_file.exists()):
        return read_chain_rollouts(run_dir)
    try:
        paths = pl.read_parquet(paths_file)
        table = pl.read_parquet(table_file, columns=[*KEYS, "segment_index", "success"])
    except (OSError, pl.exceptions.PolarsError) as exc:
        raise InputFileError(eval_dir, f"cannot read the evaluation ({exc}); run "
                             f"`sas-pipe evaluate {run_dir}` again") from None
    out = []
    role_rank = {r: i for i, r in enumerate(ROLE_ORDER)}
    rows = sorted(table.iter_rows(named=True), key=lambda r: (
        r["segment_index"], r["demo_id"], role_rank.get(r["role"], len(ROLE_ORDER))))
    by_key = paths.sort("step").partition_by(KEYS, as_dict=True)
    for row in rows:
        path = by_key.get(tuple(row[k] for k in KEYS))
        if path is None or path.height == 0:
            continue
        out.append(Rollout(row["demo_id"], row["segment"], row["role"], row["abstraction"],
                           bool(row["success"]),
                           path.select("base_x", "base_y", "base_z").to_numpy(),
                           path.select("wrist_x", "wrist_y", "wrist_z").to_numpy()))
    return out + read_chain_rollouts(run_dir)


def read_chain_rollouts(run_dir: str | Path) -> list[Rollout]:
    """evaluate --chain's episodes (RUN/evaluate/chain_paths.parquet) as rollouts of segment
    "chain": per held-out start the chained policies' path (role chosen; success: the task's)
    beside the demonstration's logged path over the same skills (role replay). None when the
    chain has not run (or ran before its paths were kept)."""
    paths_file, table_file = chain_paths_path(run_dir), chain_path(run_dir)
    if not (paths_file.exists() and table_file.exists()):
        return []
    try:
        paths = pl.read_parquet(paths_file)
        done = dict(pl.read_parquet(table_file, columns=["demo_id", "task_success"])
                    .unique("demo_id").iter_rows())
    except (OSError, pl.exceptions.PolarsError) as exc:
        raise InputFileError(paths_file, f"cannot read the chained episodes ({exc}); run "
                             f"`sas-pipe evaluate {run_dir} --chain` again") from None
    out = []
    for (demo, role), path in sorted(paths.sort("step").partition_by(
            ["demo_id", "role"], as_dict=True).items(), key=lambda kv: (
            kv[0][0], ROLE_ORDER.index(kv[0][1]) if kv[0][1] in ROLE_ORDER else 9)):
        if demo not in done:
            continue
        out.append(Rollout(demo, path["segment"][0], role, path["abstraction"][0],
                           True if role == "replay" else bool(done[demo]),
                           path.select("base_x", "base_y", "base_z").to_numpy(),
                           path.select("wrist_x", "wrist_y", "wrist_z").to_numpy()))
    return out

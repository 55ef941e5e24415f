"""RUN/refine/curves.parquet: refine's learning curves (one row per evaluated batch of episodes
of a curve); where it is and its reader, for report and users. The writers are refine's."""

from __future__ import annotations

from pathlib import Path

import polars as pl

from sas_pipe.errors import RunDirError

REFINE_DIR = "refine"
CURVES_FILE = "curves.parquet"


def load_curves(run_dir: str | Path) -> pl.DataFrame:
    path = Path(run_dir) / REFINE_DIR / CURVES_FILE
    if not path.is_file():
        raise RunDirError(run_dir, f"no {REFINE_DIR}/{CURVES_FILE}",
                          "run `sas-pipe refine RUN_DIR` first")
    return pl.read_parquet(path)

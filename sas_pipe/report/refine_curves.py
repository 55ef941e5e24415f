"""refine's learning curves, for the recording: per segment, space and start (fitted|zero), the
success rate and mean return over the fixed evaluation starts after every batch of episodes.

Read from RUN/refine/curves.parquet. A run that was never refined has none; that is not an
error.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.artifacts.curves import CURVES_FILE, REFINE_DIR
from sas_pipe.errors import InputFileError

KEYS = ["segment", "space", "abstraction", "start"]


@dataclass(frozen=True)
class Curve:
    """One learning curve: `episode[i]` explored episodes had run when the policy without
    exploration noise reached `success_rate[i]` and `mean_return[i]`."""

    segment: str
    space: str           # chosen, runner_up, worst or full
    abstraction: str
    start: str           # fitted or zero
    episode: np.ndarray
    success_rate: np.ndarray
    mean_return: np.ndarray


def read_curves(run_dir: str | Path) -> list[Curve]:
    """Every curve of RUN/refine/curves.parquet, in the file's segment order, by episode."""
    path = Path(run_dir) / REFINE_DIR / CURVES_FILE
    if not path.exists():
        return []
    try:
        table = pl.read_parquet(path, columns=[*KEYS, "episode", "success_rate",
                                               "mean_return"])
    except (OSError, pl.exceptions.PolarsError) as exc:
        raise InputFileError(path, f"cannot read the learning curves ({exc}); run "
                             f"`sas-pipe refine {run_dir}` again") from None
    out = []
    for key, rows in table.sort("episode").partition_by(KEYS, as_dict=True,
                                                         maintain_order=True).items():
        out.append(Curve(*key, rows["episode"].to_numpy(), rows["success_rate"].to_numpy(),
                         rows["mean_return"].to_numpy()))
    return out

"""The learning curve: the decision made again on the first 3, 5, 10, ... folds, and a rough
estimate of how many demonstrations would separate a segment's equivalent set."""

from __future__ import annotations

import math

import numpy as np
import polars as pl


def curve_rungs(n_folds: int) -> list[int]:
    """The fold counts of the learning curve below the full run: 3, 5, 10, 20, ... folds, each
    fewer than all of them (a fold is one demonstration up to `heldout_folds`)."""
    out, k = [], 3
    while k < n_folds:
        out.append(k)
        k = 5 if k == 3 else 2 * k
    return out


CURVE_SCHEMA = {"segment": pl.String, "segment_index": pl.Int32, "n_folds": pl.Int64,
                "n_demos": pl.Int64, "abstraction": pl.String, "eligible": pl.Boolean,
                "p_best": pl.Float64, "equivalent": pl.Boolean, "selected": pl.Boolean,
                "verdict": pl.String, "set_size": pl.Int64}


def more_demos(points: list[tuple[int, int]], n_eligible: int) -> int | None:
    """An estimate of how many demonstrations would separate a segment's equivalent set, from
    (demonstrations, set size) along the learning curve: the set size's least-squares line
    in log(demonstrations), extrapolated to one space. None when the set is one space already,
    or when it is not shrinking (then more demonstrations are unlikely to separate the
    spaces: they look equivalent). Capped at 100 times the demonstrations used: a rough
    guide, not a power calculation."""
    pts = [(n, s) for n, s in points if n > 0]
    if len(pts) < 2 or pts[-1][1] <= 1 or n_eligible < 2:
        return None
    x = np.log([n for n, _ in pts])
    y = np.array([s for _, s in pts], dtype=np.float64)
    slope, icpt = np.polyfit(x, y, 1)
    if slope >= 0:
        return None
    top = pts[-1][0] * 100
    need = float(np.exp(min((1.0 - icpt) / slope, math.log(top))))
    return math.ceil(need) if need > pts[-1][0] else None

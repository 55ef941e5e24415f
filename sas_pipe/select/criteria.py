"""Per-segment ranking: eligibility, the three criteria, rank, margin and near-ties.

- paper: the summed e_value (Fig. 2; lower is better).
- bic: n ln(RSS / n) + k ln n on the value fit, with RSS = e_value + q the weighted residual,
  n = the summed weights sum_d sum_j rho^(T_d-1-j) (the effective sample count of the weighted
  fit) and k = n_basis (as in the authors' IJCAI 2009 follow-up, which penalises the number of
  basis functions).
- heldout: the weighted value error on held-out demonstrations, summed over folds, each fold
  predicted by the fit to the other folds (see SelectConfig.heldout_folds).
All three rank the same samples within a segment, so they are comparable across abstractions.
"""

from __future__ import annotations

import math

import numpy as np

from sas_pipe.select.stats import Stats, evaluate, solve


def bic(rss: float, q: float, n_eff: float, k: int) -> float:
    if n_eff <= 0:
        return math.nan
    # rss can round to <= 0 on an exact fit; floor it at the rounding level of q.
    floor = max(abs(q), 1.0) * 1e-15
    return n_eff * math.log(max(rss, floor) / n_eff) + k * math.log(n_eff)


def heldout_error(folds: list[Stats], total: Stats, ridge: float) -> float:
    """Sum over folds of the weighted value error of the fit to the other folds."""
    err, used = 0.0, 0
    for f in folds:
        if f.n == 0:
            continue
        train = total.minus(f)
        if train.n_demos <= 0 or train.n <= 0:
            return math.nan
        w = solve(train, ridge, with_rank=False).w
        err += evaluate(w, f)
        used += 1
    return err if used else math.nan


def rank_scores(scores: np.ndarray, eligible: np.ndarray) -> np.ndarray:
    """1-based ranks among eligible rows with a finite score (ties broken by row order, which is
    the library's order); 0 elsewhere."""
    ok = eligible & np.isfinite(scores)
    idx = np.flatnonzero(ok)
    order = idx[np.argsort(scores[idx], kind="stable")]
    ranks = np.zeros(len(scores), dtype=np.int64)
    ranks[order] = np.arange(1, len(order) + 1)
    return ranks

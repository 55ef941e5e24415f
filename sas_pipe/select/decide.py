"""One segment's decision: the ranking by the selecting criterion, the equivalent set, the
selected space and the verdict.

1. `rank_segment`: every eligible space ranked by each criterion on the full data; `rank` is the
   selecting criterion's (rank 1: the best score).
2. `decide_segment`: the **equivalent set** is the best space and every eligible space whose
   criterion is at most the best's in at least `equivalence_alpha` of the bootstrap's
   resamples of the folds (a one-sided paired test: the same resample for both). For the
   heldout criterion a draw's score is by default (`equivalence_draws = "folds"`) the sum of
   the full fit's held-out fold errors over the drawn folds; `refit` takes the win rates'
   draws instead (a refit per draw, scored on its out-of-bag folds). Every space
   that ranks first in at least that share of the resamples (`p_best`) is therefore in it,
   and a space that is consistently a little worse is not. Without a bootstrap (one fold, or
   `--bootstrap 0`) the set is the best space and those within the near-tie margin.
3. **selected** is, within the set, the most compact space: the fewest state variables, then
   the fewest effective degrees of freedom of the value fit, then the highest `p_best`, then
   the rank. Never a space outside the set.
4. The **verdict**: `clear` (the set is one space), `equivalent` (several: any of them),
   `undecided` (the set holds most of the eligible spaces, or the folds are too few for the
   resampling to separate anything).
"""

from __future__ import annotations

import math

import numpy as np

from sas_pipe.model.bootstrap import compare_to_best, first_shares
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.criteria import CRITERIA, rank_scores

# The set "holds most eligible spaces" above this share of them (with at least 3 eligible).
UNDECIDED_SHARE = 0.5

VERDICTS = ("clear", "equivalent", "undecided")


def rank_segment(seg_rows: list[dict], cfg: SelectConfig, criterion: str) -> int | None:
    """Rank one segment's rows (dicts with `eligible`, every criterion's score column,
    `rss_value`, a `flags` list) in place: rank_<criterion> for every criterion, then rank,
    score, margin, margin_rel and the margin's near_tie by `criterion`. Returns the index of the
    best row (rank 1; None when no row is eligible)."""
    eligible = np.array([r["eligible"] for r in seg_rows], dtype=bool)
    for name, c in CRITERIA.items():
        ranks = rank_scores(np.array([r[c.column] for r in seg_rows], dtype=np.float64),
                            eligible)
        for r, k in zip(seg_rows, ranks):
            r[f"rank_{name}"] = int(k) if k else None
    crit = CRITERIA[criterion]
    scores = np.array([r[crit.column] for r in seg_rows], dtype=np.float64)
    ranks = np.array([r[f"rank_{criterion}"] or 0 for r in seg_rows])
    best_i = np.flatnonzero(ranks == 1)
    second = np.flatnonzero(ranks == 2)
    best = scores[best_i[0]] if len(best_i) else math.nan
    # the scale a margin is judged on, and the near-tie margin: the criterion's own
    # (model/criteria.py CRITERIA)
    if not len(best_i) or crit.scale is None:
        reference = math.nan
    else:
        reference = crit.scale(seg_rows[best_i[0]])
    tie_limit = crit.tie_margin(reference, cfg.near_tie_rel)
    for i, r in enumerate(seg_rows):
        r["criterion"] = criterion
        r["score"] = float(scores[i])
        r["rank"] = int(ranks[i]) if ranks[i] else None
        if not len(best_i) or not ranks[i]:
            r["margin"], r["margin_rel"], r["near_tie"] = math.nan, math.nan, False
            continue
        if ranks[i] == 1:
            margin = float(scores[second[0]] - best) if len(second) else math.nan
        else:
            margin = float(scores[i] - best)
        r["margin"] = margin
        r["margin_rel"] = margin / reference if reference and np.isfinite(reference) else math.nan
        r["near_tie"] = bool(ranks[i] != 1 and np.isfinite(margin) and margin <= tie_limit)
    return int(best_i[0]) if len(best_i) else None


def compactness(row: dict) -> tuple:
    """The order `selected` is taken in within the equivalent set (smallest first)."""
    edf = row.get("edf_value")
    p = row.get("p_best")
    return (row["n_state"], edf if edf is not None and np.isfinite(edf) else math.inf,
            -(p if p is not None and np.isfinite(p) else 0.0), row["rank"])


def decide_segment(seg_rows: list[dict], cfg: SelectConfig, criterion: str,
                   draws: list[np.ndarray | None] | None, n_folds: int) -> str | None:
    """Rank the rows (`rank_segment`), then set in place p_best (the share of `draws` in which
    the space ranks first), p_not_worse, excess_lo/median/hi,
    equivalent, selected, near_tie (equivalent but not selected) and verdict. `draws`: each
    row's draw scores under `criterion` (None: not bootstrapped); None for no bootstrap.
    Returns the selected abstraction (None when no row is eligible)."""
    best = rank_segment(seg_rows, cfg, criterion)
    eligible = np.array([r["eligible"] for r in seg_rows], dtype=bool)
    for r in seg_rows:
        r["win_rate"] = r.get(f"win_rate_{criterion}", math.nan)
        r["p_best"] = math.nan
        r.update(p_not_worse=math.nan, excess_lo=math.nan, excess_median=math.nan,
                 excess_hi=math.nan, equivalent=False, selected=False, verdict=None)
    if best is None:
        return None
    booted = draws is not None and draws[best] is not None
    if booted:
        cmp = compare_to_best(draws, eligible, best)
        firsts = first_shares(draws, eligible)
        for i, r in enumerate(seg_rows):
            if not eligible[i]:
                continue
            r["p_best"] = float(firsts[i])
            lo, mid, hi = (float(v) for v in cmp.excess[i])
            r.update(p_not_worse=float(cmp.p_not_worse[i]), excess_lo=lo, excess_median=mid,
                     excess_hi=hi)
            r["equivalent"] = bool(i == best or cmp.p_not_worse[i] >= cfg.equivalence_alpha)
    else:
        for i, r in enumerate(seg_rows):
            r["equivalent"] = bool(i == best or (eligible[i] and r["near_tie"]))
    members = [r for r in seg_rows if r["equivalent"]]
    pick = min(members, key=compactness)
    pick["selected"] = True
    n_eligible = int(eligible.sum())
    if n_folds < cfg.verdict_min_folds or (n_eligible >= 3
                                           and len(members) > UNDECIDED_SHARE * n_eligible):
        verdict = "undecided"
    else:
        verdict = "clear" if len(members) == 1 else "equivalent"
    for r in seg_rows:
        r["verdict"] = verdict if n_eligible else None
        r["near_tie"] = bool(r["equivalent"] and not r["selected"])
        if r["near_tie"]:
            r["flags"].append("near_tie")
    return pick["abstraction"]

"""One segment's decision: the ranking by the selecting criterion, the equivalent set, the
selected space and the verdict.

1. `rank_segment`: every eligible space ranked by each criterion on the full data; `rank` is the
   selecting criterion's (rank 1: the best score).
2. `decide_segment`: the **equivalent set** is the best space, every eligible space the test
   does not find worse than it at `equivalence_alpha` (one-sided, paired), and every space that
   ranks first in at least that share of the bootstrap's resamples (`p_best`). The test
   (`equivalence_test`):
   - `sign` (the default, for the heldout criterion): the exact sign test on the held-out
     folds (`sign_test`). On each fold the space's held-out error is compared with the best
     space's; folds where they are equal are set aside. A space is out when it is worse on so
     many of the folds that a fair coin would give as many in less than `equivalence_alpha`
     of the cases (at 20 folds: worse on 15 or more). Each fold (a demonstration, up to
     `heldout_folds`) is one vote, so a space catastrophic on one demonstration loses that
     vote, neither more (its error does not outweigh the others) nor less (it is not
     averaged away); a space a little worse on every fold is out.
   - `signed_rank`: Wilcoxon's exact signed-rank test on the log of each fold's error ratio
     (`sign_test(ranked=True)`): a fold votes with the rank of its ratio's size.
   - `bootstrap`: the space's criterion is at most the best's in at least `equivalence_alpha`
     of the bootstrap's resamples of the folds. For the heldout criterion a draw's score is by
     default (`equivalence_draws = "folds"`) the sum of the full fit's held-out fold errors
     over the drawn folds; `refit` takes the win rates' draws instead (a refit per draw,
     scored on its out-of-bag folds). The paper's criterion and BIC have no per-fold errors:
     they always take this test.
   Without a bootstrap (`--bootstrap 0`) the fold tests still decide; the bootstrap test's
   set is then the best space and those within the near-tie margin (also with one fold).
   The best space is rank 1 (the least summed criterion) by default (`best_by = "sum"`);
   with `best_by = "majority"` and the heldout criterion's fold errors it is the fold
   majority's best (`fold_majority`: better than each other space on most folds, over the
   pairs; Copeland), and `p_best` the share of the resamples in which a space is that best.
   With `best_by = "majority_core"` the set stays the sum's; only the core (below) is around
   the fold majority's best.
3. **selected** is, within the set, the most compact space: the fewest state variables, then
   the fewest effective degrees of freedom of the value fit, then the highest `p_best`, then
   the rank. Never a space outside the set. With `choose_from = "core"` (the default) it is
   taken from the set's core only: the best and the members worse than it on at most half of
   the compared folds (`chosen_from`).
4. The **verdict**: `clear` (the set is one space), `equivalent` (several: any of them),
   `undecided` (the set holds most of the eligible spaces, or the folds are too few for the
   test to separate anything).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sas_pipe.model.bootstrap import compare_to_best, first_shares
from sas_pipe.model.bootstrap import draws as fold_draws
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.criteria import CRITERIA, rank_scores

# The set "holds most eligible spaces" above this share of them (with at least 3 eligible).
UNDECIDED_SHARE = 0.5

VERDICTS = ("clear", "equivalent", "undecided")


def binomial_tail(k: int, n: int) -> float:
    """P(X >= k) for X ~ Binomial(n, 1/2), exactly (1 for k <= 0)."""
    if k <= 0:
        return 1.0
    if k > n:
        return 0.0
    return sum(math.comb(n, j) for j in range(k, n + 1)) / 2.0 ** n


@dataclass(frozen=True)
class SignTest:
    """Every space of a segment against the best one, fold by fold. worse: the folds on
    which its held-out error exceeds the best's; compared: the folds where the two differ (a
    fold the best has no finite error on is left out; one the space has none on counts as
    worse); p: the one-sided sign test's p-value of "not worse" (P(X >= worse) for X ~
    Binomial(compared, 1/2); 1 for the best). -1 and NaN where the space is ineligible or has
    no folds."""

    worse: np.ndarray
    compared: np.ndarray
    p: np.ndarray


def signed_rank_tail(ranks2: np.ndarray, observed2: int) -> float:
    """P(W >= observed2) where W is the sum of a random subset of `ranks2` (each in or out
    with probability 1/2): the exact sign-flip distribution of Wilcoxon's signed-rank
    statistic, on doubled (mid)ranks so that ties stay whole numbers."""
    ranks2 = np.asarray(ranks2, dtype=np.int64)
    total = int(ranks2.sum())
    if observed2 <= 0:
        return 1.0
    if observed2 > total:
        return 0.0
    counts = np.zeros(total + 1)
    counts[0] = 1.0
    for r in ranks2:
        if r > 0:
            counts[r:] = counts[r:] + counts[:-r].copy()
    return float(counts[observed2:].sum() / counts.sum())


def _doubled_ranks(a: np.ndarray) -> np.ndarray:
    """2 x the average ranks (1-based) of a's values, ties sharing their mean rank."""
    order = np.argsort(a, kind="stable")
    srt = a[order]
    out = np.empty(len(a), dtype=np.int64)
    i = 0
    while i < len(a):
        j = i
        while j + 1 < len(a) and srt[j + 1] == srt[i]:
            j += 1
        out[order[i:j + 1]] = i + j + 2        # 2 x the mean of ranks i+1 .. j+1
        i = j + 1
    return out


def sign_test(folds: list[np.ndarray | None], eligible: np.ndarray, best: int,
              ranked: bool = False) -> SignTest:
    """The exact one-sided sign test of each eligible space's per-fold held-out errors
    (`folds`: (K,) per space, None without them) against those of space `best`; `ranked`:
    Wilcoxon's signed-rank test instead, on the log of each fold's error ratio (a fold's
    vote weighs the rank of its ratio among the folds: a catastrophic fold counts the most,
    but no more than the largest rank)."""
    n_ab = len(folds)
    worse = np.full(n_ab, -1, dtype=np.int64)
    compared = np.full(n_ab, -1, dtype=np.int64)
    p = np.full(n_ab, math.nan)
    ref = folds[best]
    if ref is None:
        return SignTest(worse, compared, p)
    ref = np.asarray(ref, dtype=np.float64)
    ok = np.isfinite(ref)
    for i in range(n_ab):
        if not eligible[i] or folds[i] is None:
            continue
        x = np.asarray(folds[i], dtype=np.float64)
        if x.shape != ref.shape:
            raise ValueError(f"space {i} has {x.shape} fold errors, the best {ref.shape}")
        x, r = np.where(np.isfinite(x), x, np.inf)[ok], ref[ok]
        up, down = x > r, x < r
        w = int(up.sum())
        n = w + int(down.sum())
        if ranked:
            diff = up | down
            with np.errstate(divide="ignore", invalid="ignore"):
                size = np.abs(np.log(x[diff]) - np.log(r[diff]))
            # a ratio with a zero error on one side is the largest; NaN cannot arise (x != r)
            ranks2 = _doubled_ranks(np.where(np.isnan(size), np.inf, size))
            p[i] = signed_rank_tail(ranks2, int(ranks2[up[diff]].sum()))
        else:
            p[i] = binomial_tail(w, n)
        worse[i], compared[i] = w, n
    return SignTest(worse, compared, p)


def fold_majority(folds: list[np.ndarray | None], eligible: np.ndarray,
                  mult: np.ndarray | None = None) -> np.ndarray:
    """The best space by fold majority (Copeland's rule) among the eligible spaces with fold
    errors (`folds`: (K,) held-out errors per space, None without them): a space scores +1
    for each other space it is lower than on more of the folds, -1 for each it is higher than
    on more (0 for a draw), and the highest score is the best; ties go to the least summed
    error, then to the first in library order. A non-finite fold error is above every finite
    one. A catastrophic demonstration is one fold's vote, as in the sign test, so it cannot
    make a space that is worse on most demonstrations the best. `mult`: (n_draws, K) fold
    multiplicities (bootstrap.draws), each draw's folds counted as often as drawn, in the
    votes and the sums; None: every fold once. Returns (n_draws,) indices into `folds` (one
    for mult None); -1 where no eligible space has fold errors."""
    live = [i for i, f in enumerate(folds) if eligible[i] and f is not None]
    n_draws = 1 if mult is None else len(mult)
    if not live:
        return np.full(n_draws, -1, dtype=np.int64)
    e = np.stack([np.asarray(folds[i], dtype=np.float64) for i in live])      # (L, K)
    finite = np.isfinite(e)
    e = np.where(finite, e, np.inf)
    m = np.ones((1, e.shape[1])) if mult is None else np.asarray(mult, dtype=np.float64)
    lower = (e[:, None, :] < e[None, :, :]).astype(np.float64)       # [i, j, k]: i below j
    wins = np.einsum("ijk,dk->dij", lower, m)                         # (D, L, L)
    score = np.sign(wins - wins.transpose(0, 2, 1)).sum(axis=2)       # (D, L)
    total = m @ np.where(finite, e, 0.0).T                            # (D, L) summed errors
    total[(m @ (~finite).T.astype(np.float64)) > 0] = np.inf
    # among the top scores the least sum (an infinite one above every finite one, still
    # above every lower score); argmin takes the first of equals: library order
    top = score == score.max(axis=1, keepdims=True)
    key = np.where(top, np.minimum(total, np.finfo(np.float64).max), np.inf)
    pick = np.argmin(key, axis=1)
    return np.asarray(live, dtype=np.int64)[pick]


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


def chosen_from(members: list[dict], best: dict, choose_from: str) -> list[dict]:
    """The members of the equivalent set `selected` is taken from. `core`: the best and the
    members the fold test found worse than it on at most half of the folds it compared. The
    set's edge (a space worse on up to 14 of 20 folds is still in) is where the most compact
    member often sits, and an edge member of one set of demonstrations is often out of
    another's (studies/equivalence_agreement). Without fold counts (the bootstrap test) every
    member."""
    counted = [r for r in members if r is not best and r["folds_compared"] is not None]
    if choose_from != "core" or not counted:
        return members
    return [best] + [r for r in counted if 2 * r["folds_worse"] <= r["folds_compared"]]


def core_around(seg_rows: list[dict], members: list[dict], fold_errors: list,
                eligible: np.ndarray, ranked: bool) -> list[dict]:
    """`best_by = "majority_core"`: the members of the set (tested against the least summed
    error) `selected` is taken from: the fold majority's best (`fold_majority`) and the
    members worse than it on at most half of the folds the fold test compares with it; the
    whole set if none is. The set's own counts (`folds_worse`) stay against its best."""
    centre = int(fold_majority(fold_errors, eligible)[0])
    test = sign_test(fold_errors, eligible, centre, ranked)
    ids = {id(r) for r in members}
    pool = [r for i, r in enumerate(seg_rows) if id(r) in ids
            and (i == centre or 0 <= 2 * test.worse[i] <= test.compared[i])]
    return pool or members


def decide_segment(seg_rows: list[dict], cfg: SelectConfig, criterion: str,
                   draws: list[np.ndarray | None] | None, n_folds: int,
                   fold_errors: list[np.ndarray | None] | None = None) -> str | None:
    """Rank the rows (`rank_segment`), then set in place p_best (the share of `draws` in which
    the space ranks first), p_not_worse (the test's: the sign test's p-value, or the share of
    draws at most the best's), folds_worse and folds_compared (the sign test's counts),
    excess_lo/median/hi, equivalent, selected, near_tie (equivalent but not selected) and
    verdict. `draws`: each row's draw scores under `criterion` (None: not bootstrapped); None
    for no bootstrap. `fold_errors`: each row's (K,) held-out errors per fold (None: none),
    which the sign test compares; None for none (the bootstrap test then decides).
    Returns the selected abstraction (None when no row is eligible)."""
    best = rank_segment(seg_rows, cfg, criterion)
    eligible = np.array([r["eligible"] for r in seg_rows], dtype=bool)
    for r in seg_rows:
        r["win_rate"] = r.get(f"win_rate_{criterion}", math.nan)
        r["p_best"] = math.nan
        r.update(p_not_worse=math.nan, excess_lo=math.nan, excess_median=math.nan,
                 excess_hi=math.nan, equivalent=False, selected=False, verdict=None,
                 folds_worse=None, folds_compared=None)
    if best is None:
        return None
    majority = (cfg.best_by == "majority" and fold_errors is not None
                and fold_errors[best] is not None)
    if majority:
        best = int(fold_majority(fold_errors, eligible)[0])
    booted = draws is not None and draws[best] is not None
    signed = (cfg.equivalence_test in ("signed_rank", "sign") and fold_errors is not None
              and fold_errors[best] is not None)
    firsts = np.zeros(len(seg_rows))
    if booted:
        cmp = compare_to_best(draws, eligible, best)
        if majority:
            # the resamples behind `draws` (select.stage.plan_solves), each decided as the
            # full data are
            mult = fold_draws(len(fold_errors[best]), cfg.bootstrap_draws, cfg.bootstrap_seed)
            firsts = np.full(len(seg_rows), math.nan)
            won = fold_majority(fold_errors, eligible, mult)
            counts = np.bincount(won[won >= 0], minlength=len(seg_rows))
            firsts[eligible] = counts[eligible] / len(mult)
        else:
            firsts = first_shares(draws, eligible)
        for i, r in enumerate(seg_rows):
            if not eligible[i]:
                continue
            r["p_best"] = float(firsts[i])
            lo, mid, hi = (float(v) for v in cmp.excess[i])
            r.update(p_not_worse=float(cmp.p_not_worse[i]), excess_lo=lo, excess_median=mid,
                     excess_hi=hi)
            r["equivalent"] = bool(i == best or cmp.p_not_worse[i] >= cfg.equivalence_alpha)
    if signed:
        test = sign_test(fold_errors, eligible, best, cfg.equivalence_test == "signed_rank")
        for i, r in enumerate(seg_rows):
            if not eligible[i]:
                continue
            if test.compared[i] >= 0:
                r.update(folds_worse=int(test.worse[i]), folds_compared=int(test.compared[i]),
                         p_not_worse=float(test.p[i]))
            # the best; not found worse; or first in at least alpha of the resamples
            r["equivalent"] = bool(i == best or test.p[i] >= cfg.equivalence_alpha
                                   or firsts[i] >= cfg.equivalence_alpha)
    elif not booted:
        for i, r in enumerate(seg_rows):
            r["equivalent"] = bool(i == best or (eligible[i] and r["near_tie"]))
    members = [r for r in seg_rows if r["equivalent"]]
    if (cfg.best_by == "majority_core" and cfg.choose_from == "core" and signed
            and any(r["folds_compared"] is not None for r in members)):
        pool = core_around(seg_rows, members, fold_errors, eligible,
                           cfg.equivalence_test == "signed_rank")
    else:
        pool = chosen_from(members, seg_rows[best], cfg.choose_from)
    pick = min(pool, key=compactness)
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

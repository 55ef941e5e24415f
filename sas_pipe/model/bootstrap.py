"""Stability of a segment's ranking: a bootstrap over the held-out folds' statistics.

The reduce keeps at most `heldout_folds` fold sums per (segment, abstraction) and never one
set of statistics per demonstration (memory stays flat in the number of demonstrations), so
the bootstrap resamples folds: with K folds (K = the number of demonstrations up to
`heldout_folds`, leave one demonstration out; otherwise demonstration i is in fold i mod K, so
a fold is a fixed group of demonstrations), a draw takes K folds with replacement, the same
draw for every abstraction of the segment. For each abstraction and draw:

- the statistics of the draw are the folds' sums weighted by how often each was drawn, and
  the value function is refitted to them (one solve, the run's ridge);
- paper: the draw's in-sample e_value of that refit;
- heldout: the out-of-bag error: the refit's weighted value error on the folds the draw left
  out (the same samples for every abstraction of the segment, so comparable across them);
- bic: the draw's BIC, with the residual and the weight sum of the draw and the full fit's
  effective degrees of freedom (an eigendecomposition per draw would cost 5x the solve).

An abstraction's win rate under a criterion is the fraction of draws (those where some
eligible abstraction has a finite score) in which it scores lowest among the eligible ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sas_pipe.model.batched import FoldStack, weighted_solves
from sas_pipe.model.criteria import CRITERIA, Scores
from sas_pipe.model.stats import Stats

BOOT_CRITERIA = tuple(CRITERIA)   # every registered criterion is drawn


def draws(n_folds: int, n_draws: int, seed: int) -> np.ndarray:
    """(n_draws, n_folds) multiplicities: each row a resample of the folds with replacement."""
    rng = np.random.default_rng(seed)
    return rng.multinomial(n_folds, np.full(n_folds, 1.0 / n_folds), size=n_draws).astype(
        np.float64)


def draw_scores(folds: list[Stats], mult: np.ndarray, ridge: float, edf: float
                ) -> dict[str, np.ndarray]:
    """{criterion: (n_draws,) score of one abstraction in each draw} (NaN where undefined).

    Draws with the same multiplicities are the same refit, so each distinct row of `mult` is
    solved once and its scores copied to its draws: with few folds (2 demonstrations have 3
    possible draws) that is most of the cost, and the scores are the same bits. The refits of
    all distinct draws are one batched factorisation over the functions the samples reach
    (`batched.weighted_solves`): the same numbers as one dense solve per draw up to rounding,
    at a small fraction of the cost."""
    st = FoldStack.of(folds)
    rows, which = np.unique(mult, axis=0, return_inverse=True)
    out = {c: np.full(len(rows), math.nan) for c in BOOT_CRITERIA}
    _, per_fold = weighted_solves(st, rows, ridge)
    solved = np.isfinite(per_fold).all(axis=1)
    for i in np.flatnonzero(solved):
        m, pf = rows[i], per_fold[i]
        oob = (m == 0) & (st.sw > 0)
        s = Scores(e_value=float(m @ pf), q=float(m @ st.q), sw=float(m @ st.sw), edf=edf,
                   heldout=float((pf + st.q)[oob].sum()) if oob.any() else math.nan)
        for name, c in CRITERIA.items():
            out[name][i] = c.score(s)
    return {c: v[which.reshape(-1)] for c, v in out.items()}


def first_shares(scores: list[np.ndarray | None], eligible: np.ndarray) -> np.ndarray:
    """(n_abstractions,) the share of draws in which each eligible abstraction scores lowest
    among the eligible ones (draws where some has a finite score; None: never first; NaN for
    the ineligible). Ties go to the first in library order, as in the ranking."""
    n_ab = len(scores)
    rates = np.full(n_ab, math.nan)
    rates[np.asarray(eligible, bool)] = 0.0
    live = [i for i in range(n_ab) if eligible[i] and scores[i] is not None]
    if live:
        S = np.stack([scores[i] for i in live])            # (n_live, n_draws)
        ok = np.isfinite(S).any(axis=0)
        if ok.any():
            S = np.where(np.isfinite(S), S, np.inf)[:, ok]
            counts = np.bincount(np.argmin(S, axis=0), minlength=len(live))
            rates[live] = counts / ok.sum()
    return rates


def win_rates(scores: list[dict[str, np.ndarray] | None], eligible: np.ndarray
              ) -> dict[str, np.ndarray]:
    """{criterion: (n_abstractions,) win rate} from each abstraction's draw scores (None for
    abstractions not bootstrapped: they never win): `first_shares` per criterion."""
    return {c: first_shares([None if s is None else s[c] for s in scores], eligible)
            for c in BOOT_CRITERIA}


@dataclass(frozen=True)
class Comparison:
    """Every abstraction of a segment against the best one, draw by draw (paired: the same
    resample of the folds for both). p_not_worse: the share of draws in which its criterion
    is at most the best's (1 for the best); excess: the 5th, 50th and 95th percentile of
    (score - best score) / |best score| over the draws. NaN where the abstraction is
    ineligible or has no finite draw."""

    p_not_worse: np.ndarray
    excess: np.ndarray      # (n_abstractions, 3)


def compare_to_best(scores: list[np.ndarray | None], eligible: np.ndarray, best: int
                    ) -> Comparison:
    """The paired comparison of each abstraction's draw scores (one criterion; None for
    abstractions not bootstrapped) with those of abstraction `best`. A draw in which the
    best has no finite score does not count; a space without a finite score in a draw loses
    it."""
    n_ab = len(scores)
    p = np.full(n_ab, math.nan)
    ex = np.full((n_ab, 3), math.nan)
    ref = scores[best]
    if ref is None:
        return Comparison(p, ex)
    ok = np.isfinite(ref)
    if not ok.any():
        return Comparison(p, ex)
    r = ref[ok]
    for i in range(n_ab):
        if not eligible[i] or scores[i] is None:
            continue
        s = scores[i][ok]
        s = np.where(np.isfinite(s), s, np.inf)
        p[i] = float(np.mean(s <= r))
        rel = (s - r) / np.where(np.abs(r) > 0, np.abs(r), 1.0)
        # No interpolation between draws: a draw the space cannot score (inf) stays inf.
        ex[i] = np.quantile(rel, [0.05, 0.5, 0.95], method="inverted_cdf")
    p[best], ex[best] = 1.0, 0.0
    return Comparison(p, ex)

"""Per-segment ranking: eligibility, the three criteria, rank, margin and near-ties.

- paper: the summed e_value (Fig. 2; lower is better).
- bic: n ln(RSS / n) + k ln n on the value fit, with RSS = e_value + q the weighted residual,
  n = the summed weights sum_d sum_j rho^(T_d-1-j) (the effective sample count of the weighted
  fit) and k = the fit's effective degrees of freedom, trace of the hat matrix of the ridge
  fit (Solution.edf). The authors' IJCAI 2009 follow-up penalises the number of basis
  functions; here that number is ~200 for every space, and most of those functions are never
  reached by the data, so it penalised nothing.
- heldout: the weighted value error on held-out demonstrations, summed over folds, each fold
  predicted by the fit to the other folds (see SelectConfig.heldout_folds), from the fold sums
  (the training statistics of fold f are the total minus fold f: no refit from rows).
All three rank the same samples within a segment, so they are comparable across abstractions.

The same fold solves give the policy's held-out action error for each ridge of a grid
(`heldout_scores`), from which the policy's ridge is chosen; it is weighted as the policy fit
is (rho, or uniform when the statistics keep the policy's own).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sas_pipe.model.stats import (
    Stats,
    evaluate,
    fold_supports,
    policy_error,
    policy_error_of,
    ridge_for,
    ridge_solve,
)


def bic(rss: float, q: float, n_eff: float, k: int) -> float:
    if n_eff <= 0:
        return math.nan
    # rss can round to <= 0 on an exact fit; floor it at the rounding level of q.
    floor = max(abs(q), 1.0) * 1e-15
    return n_eff * math.log(max(rss, floor) / n_eff) + k * math.log(n_eff)


@dataclass(frozen=True)
class HeldOut:
    """Held-out errors of one (segment, abstraction) from its fold sums.

    value: the value error (the heldout criterion); policy: (len(policy_ridges),) the weighted
    squared action error of the policy fitted with each ridge of the grid; NaN where a fold
    has no training demonstration. value_basis_policy: with a policy basis of its own and
    `value_basis_policy=True`, the same errors of a policy in the value basis (what a run
    without the policy basis chooses its ridge by); else None. value_folds: (K,) each fold's
    share of `value` (0 for a fold without samples): the paired resampling of the decision
    (select.decide) sums them per draw.
    """

    value: float
    policy: np.ndarray
    value_basis_policy: np.ndarray | None = None
    value_folds: np.ndarray | None = None


def _shared_basis_fold(train: Stats, f: Stats, ridge: float, grid: tuple[float, ...],
                       n: int | None = None) -> tuple[float, np.ndarray]:
    """The value error on fold f and the policy's on every ridge of the grid, the policy in
    the value basis with the value's weights (A, c, d): the value and the policy of one ridge
    are one solve. n: the functions the ridges' mean diagonal is over (default train's)."""
    v_err, p_err = 0.0, np.zeros(len(grid))
    for r in dict.fromkeys((ridge, *grid)):
        lam = ridge_for(train.A, r, n)
        want_v = r == ridge
        rhs = np.column_stack([train.b, train.c]) if want_v else train.c
        sol = ridge_solve(train.A, rhs, lam)
        if want_v:
            v_err = evaluate(sol[:, 0], f)
            sol = sol[:, 1:]
        for g, rg in enumerate(grid):
            if rg == r:
                p_err[g] = policy_error(sol, f)
    return v_err, p_err


def _own_policy_fold(train: Stats, f: Stats, grid: tuple[float, ...],
                     n: int | None = None) -> np.ndarray:
    """The policy's error on fold f for every ridge of the grid, from its own statistics."""
    Ap, cp, _ = train.policy_stats()
    return _policy_grid_errors(Ap, cp, f.policy_stats(), grid, n)


def _policy_grid_errors(Ap: np.ndarray, cp: np.ndarray,
                        held: tuple[np.ndarray, np.ndarray, np.ndarray],
                        grid: tuple[float, ...], n: int | None = None) -> np.ndarray:
    """_own_policy_fold from the arrays: the training policy statistics Ap, cp and the
    held-out fold's (A, c, d) (`policy_error_of`)."""
    lams = [ridge_for(Ap, r, n) for r in grid]
    # every ridge's system at once: numpy solves a stack one matrix at a time with the same
    # LAPACK call as a single system, so the weights are ridge_solve's, bit for bit; a
    # singular one (lstsq) sends the grid back one by one, as ridge_solve does
    eye = np.eye(Ap.shape[0])
    try:
        W = np.linalg.solve(np.stack([Ap + lam * eye for lam in lams]),
                            np.broadcast_to(cp, (len(lams), *cp.shape)))
    except np.linalg.LinAlgError:
        W = [ridge_solve(Ap, cp, lam) for lam in lams]
    return np.array([policy_error_of(w, *held) for w in W])


def _policy_folds_errors(folds: list[Stats], total: Stats, supports: list, use: list[int],
                         grid: tuple[float, ...], n: int | None) -> list[np.ndarray]:
    """`_policy_grid_errors` of every fold in `use` (each fitted to total - fold over its
    support), in that order. The folds whose policy functions are the same (most) are one
    stacked solve of every (fold, ridge) system and one stacked error: the same LAPACK call
    per matrix and the same products and sums per element as fold by fold (the numbers are
    the same bits; tests/select/test_heldout_batch.py), without twenty sets of small calls."""
    out: dict[int, np.ndarray] = {}
    groups: dict[bytes, list[int]] = {}
    for i in use:
        keep, kp = supports[i]
        if total.own_policy_basis:   # its own functions (None: all), whatever the value's
            key = b"all" if kp is None else b"p" + np.asarray(kp, np.int64).tobytes()
        else:
            key = b"v" + np.asarray(keep, np.int64).tobytes()
        groups.setdefault(key, []).append(i)
    for members in groups.values():
        helds = [folds[i].policy_restricted(*supports[i]) for i in members]
        Ap, cp, _ = total.policy_restricted(*supports[members[0]])
        trains = [(Ap - h[0], cp - h[1]) for h in helds]
        G, q = len(grid), Ap.shape[0]
        eye = np.eye(q)
        try:
            M = np.stack([At + ridge_for(At, r, n) * eye for At, _ in trains for r in grid])
            rhs = np.stack([ct for _, ct in trains for _ in grid])
            W = np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError:     # some system singular: fold by fold, as before
            for i, (At, ct), h in zip(members, trains, helds):
                out[i] = _policy_grid_errors(At, ct, h, grid, n)
            continue
        W = W.reshape(len(members), G, *cp.shape)
        A = np.stack([h[0] for h in helds])[:, None]          # (F, 1, q, q)
        c = np.stack([h[1] for h in helds])[:, None]
        d = np.stack([h[2] for h in helds])[:, None]
        AW = np.matmul(A, W)
        e = (np.einsum("fgpk,fgpk->fgk", W, AW) - 2.0 * np.einsum("fgpk,fgpk->fgk", W, c)
             + d)
        for j, i in enumerate(members):
            out[i] = np.array([float(np.sum(e[j, g])) for g in range(G)])
    return [out[i] for i in use]


def heldout_scores(folds: list[Stats], total: Stats, ridge: float,
                   policy_ridges: tuple[float, ...], value_basis_policy: bool = False,
                   support: str = "all") -> HeldOut:
    """Leave-one-fold-out: for each fold f, fit to total - f (value with `ridge`, policy with
    every ridge of `policy_ridges`, all relative to mean(diag A) of the training sums) and
    sum the errors on f. One solve per distinct ridge and fold.

    support: "all" (every function) or "data": fold f's fits are over the functions some
    sample of the *other* folds reaches (`fold_supports`), the held-out fold's own samples
    decide nothing about them; the ridges stay relative to the declared basis' size.

    value_basis_policy: for a policy in its own basis weighted like the value (rho), also
    the errors of the value basis' policy, from the solves a run without the policy basis
    makes: its value comes out of a joint solve with that policy, and so, bit for bit, does
    this one's (at ridge 1e-8 a solve alone differs in the 8th digit)."""
    # imported here: batched imports scipy.linalg (a third of a second), which the config
    # (it imports this module for the criteria's names) does not need; every task module
    # imports batched itself (fitting.mapreduce, through bootstrap), before a task's BLAS limit
    from sas_pipe.model.batched import leave_one_out_errors

    grid = tuple(policy_ridges)
    v_err, p_err, used = 0.0, np.zeros(len(grid)), 0
    ref_err = np.zeros(len(grid)) if value_basis_policy else None
    nan = HeldOut(math.nan, np.full(len(grid), math.nan),
                  None if ref_err is None else np.full(len(grid), math.nan))
    value_alone: np.ndarray | None = None
    supports = fold_supports(folds) if support == "data" else None
    n_value = n_policy = None
    if supports is not None:
        n_value = total.A.shape[0]
        n_policy = total.Ap.shape[0] if total.own_policy_basis else n_value
    per_fold = np.zeros(len(folds))
    if (supports is not None and total.separate_policy
            and not (total.own_policy_basis and ref_err is not None)):
        # the value fits of every fold are one batched solve from the folds' sums
        # (leave_one_out_errors), and the policy's need only the policy statistics over
        # each fold's functions: restricted alone, the same numbers as from the restricted
        # statistics below, without twice the value basis' n_basis^2 entries per fold
        use = []
        for i, f in enumerate(folds):
            if f.n == 0:
                continue
            if total.n_demos - f.n_demos <= 0 or total.n - f.n <= 0:
                return nan
            use.append(i)
        if not use:
            return nan
        value_alone = leave_one_out_errors(folds, total, ridge, [k for k, _ in supports])
        for errs in _policy_folds_errors(folds, total, supports, use, grid, n_policy):
            p_err += errs          # in fold order, as one fold at a time summed them
        for i in use:
            v = float(value_alone[i])
            v_err += v
            per_fold[i] = v
        return HeldOut(v_err, p_err, ref_err, per_fold)
    for i, f in enumerate(folds):
        if f.n == 0:
            continue
        if supports is not None:   # the fit over what the training folds reach
            # restricted, then subtracted: the same numbers as the other way round (entry by
            # entry), without the full n_basis^2 difference
            f = f.restrict(*supports[i])
            train = total.restrict(*supports[i]).minus(f)
        else:
            train = total.minus(f)
        if train.n_demos <= 0 or train.n <= 0:
            return nan
        if train.own_policy_basis and ref_err is not None:
            v, ref = _shared_basis_fold(train, f, ridge, grid, n_value)
            ref_err += ref
            p_err += _own_policy_fold(train, f, grid, n_policy)
        elif train.separate_policy:   # the policy has its own statistics (uniform, or basis)
            if value_alone is None:   # the value fits of every fold: one batched solve
                value_alone = leave_one_out_errors(
                    folds, total, ridge, None if supports is None else [k for k, _ in supports])
            v = float(value_alone[i])
            p_err += _own_policy_fold(train, f, grid, n_policy)
        else:
            v, p = _shared_basis_fold(train, f, ridge, grid, n_value)
            p_err += p
        v_err += v
        per_fold[i] = v
        used += 1
    return HeldOut(v_err, p_err, ref_err, per_fold) if used else nan


def rank_scores(scores: np.ndarray, eligible: np.ndarray) -> np.ndarray:
    """1-based ranks among eligible rows with a finite score (ties broken by row order, which is
    the library's order); 0 elsewhere."""
    ok = eligible & np.isfinite(scores)
    idx = np.flatnonzero(ok)
    order = idx[np.argsort(scores[idx], kind="stable")]
    ranks = np.zeros(len(scores), dtype=np.int64)
    ranks[order] = np.arange(1, len(order) + 1)
    return ranks


@dataclass(frozen=True)
class Scores:
    """What a criterion is computed from, for the full fit or for one bootstrap draw (the
    draw's statistics are the folds' sums weighted by their multiplicities).

    e_value: the in-sample value error w'Aw - 2 w.b; q: the summed weighted squared return
    (so e_value + q is the weighted residual); sw: the summed weights; edf: the value fit's
    effective degrees of freedom (the full fit's, in a draw); heldout: the held-out value error
    (the full fit's folds, or a draw's out-of-bag folds); NaN where there is none."""

    e_value: float
    q: float
    sw: float
    edf: float
    heldout: float


@dataclass(frozen=True)
class Criterion:
    """A way to score a space's fit in a segment (lower is better), registered in CRITERIA.

    column: its selection.parquet column (rank_<name> and win_rate_<name> follow from the name);
    score: the score from a fit's or a draw's Scores;
    scale: the reference a relative margin is taken against, from the best row of a segment
        (None: margins are absolute, in the score's own units);
    tie_margin: the margin within which a rival is a near-tie (without a bootstrap), from the
        reference and the run's `near_tie_rel`."""

    name: str
    column: str
    score: Callable[[Scores], float]
    scale: Callable[[dict], float] | None
    tie_margin: Callable[[float, float], float]


# BIC differences are log-likelihood units, judged absolutely: under 2 is "not worth more than a
# bare mention" (Kass & Raftery 1995).
NEAR_TIE_BIC = 2.0


def _relative(reference: float, near_tie_rel: float) -> float:
    return near_tie_rel * reference


CRITERIA: dict[str, Criterion] = {c.name: c for c in (
    # e_value carries the common offset -sum rho^. R^2: its margins are measured against the
    # error actually left, the best fit's weighted residual
    Criterion("paper", "e_value", lambda s: s.e_value,
              lambda best: abs(best["rss_value"]), _relative),
    Criterion("bic", "bic", lambda s: bic(s.e_value + s.q, s.q, s.sw, s.edf), None,
              lambda reference, rel: NEAR_TIE_BIC),
    Criterion("heldout", "heldout", lambda s: s.heldout, lambda best: abs(best["heldout"]),
              _relative),
)}

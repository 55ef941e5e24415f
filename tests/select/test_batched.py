"""The batched solves of the held-out folds and the bootstrap draws (model/batched.py) against
the direct computation they replace: one dense solve per weighted sum (ridge_solve, and
numpy.linalg.lstsq on the stacked ridge system), on small data with functions no sample
reaches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sas_pipe.model.basis import Basis
from sas_pipe.model.batched import (
    FoldStack,
    leave_one_out_errors,
    ridge_solves,
    weighted_solves,
)
from sas_pipe.model.bootstrap import draw_scores, draws
from sas_pipe.model.criteria import bic
from sas_pipe.model.stats import Stats, batch_stats, evaluate, ridge_for, ridge_solve


def _folds(rng, basis: Basis, K: int, lo: float = 0.2, hi: float = 0.6) -> list[Stats]:
    """K folds of two short demonstrations each, the state kept in [lo, hi] so that the RBFs
    near the ends of the ranges are never reached (dead functions)."""
    folds = []
    for _ in range(K):
        s = Stats.zeros(basis.n_basis, 2)
        for _ in range(2):
            T = int(rng.integers(5, 15))
            X = rng.uniform(lo, hi, size=(T, len(basis.columns)))
            cols, vals = basis.band(X)
            s.add(batch_stats(cols, vals, basis.n_basis, rng.normal(size=(T, 2)),
                              rng.normal(size=T) * 3.0, 0.9))
        folds.append(s)
    return folds


def _direct(folds: list[Stats], m: np.ndarray, ridge: float) -> np.ndarray:
    """The weights of the ridge fit to sum_f m_f folds, by one dense solve (the old path)."""
    A = sum(mf * f.A for mf, f in zip(m, folds))
    b = sum(mf * f.b for mf, f in zip(m, folds))
    return ridge_solve(A, b, ridge_for(A, ridge))


@pytest.fixture
def basis() -> Basis:
    cols = ["s.x.a", "s.x.b", "s.x.c"]
    return Basis.rbf(cols, {c: (0.0, 1.0) for c in cols}, n_rbf=30)


def test_ridge_solves_match_lstsq_on_the_ridge_system(rng):
    n, q = 5, 7
    X = rng.normal(size=(n, 12, q))
    A = np.einsum("nti,ntj->nij", X, X)
    b = rng.normal(size=(n, q))
    lam = rng.uniform(1e-3, 1.0, n)
    W = ridge_solves(A.copy(), b, lam)
    for k in range(n):
        # (A + lam I) w = b as least squares on rows [X; sqrt(lam) I] w = [y; 0], y with X'y = b
        want = np.linalg.lstsq(A[k] + lam[k] * np.eye(q), b[k], rcond=None)[0]
        np.testing.assert_allclose(W[k], want, rtol=1e-10, atol=1e-12)


def test_ridge_solves_fall_back_when_not_positive_definite():
    A = np.zeros((2, 3, 3))
    A[:, 0, 0] = 1.0              # singular: ridge 0 cannot be factorised
    b = np.array([[2.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    W = ridge_solves(A.copy(), b, np.zeros(2))
    np.testing.assert_allclose(W, [[2.0, 0.0, 0.0], [3.0, 0.0, 0.0]])


def test_weighted_solves_equal_one_dense_solve_per_draw(rng, basis):
    folds = _folds(rng, basis, 5)
    st = FoldStack.of(folds)
    assert 0 < len(st.idx) < basis.n_basis          # some functions are never reached
    mult = np.vstack([draws(5, 30, 3), np.zeros(5)])  # the last: no samples at all
    # a ridge that keeps the weights well determined, so that they can be compared at 1e-8
    W, per_fold = weighted_solves(st, mult, 1e-3)
    for i, m in enumerate(mult[:-1]):
        w = _direct(folds, m, 1e-3)
        np.testing.assert_allclose(st.expand(W[i]), w, rtol=1e-8, atol=1e-10)
        want = [float(w @ f.A @ w - 2.0 * w @ f.b) for f in folds]
        np.testing.assert_allclose(per_fold[i], want, rtol=1e-9, atol=1e-9)
    assert np.isnan(per_fold[-1]).all() and np.isnan(W[-1]).all()


def test_leave_one_out_equals_refit_of_total_minus_fold(rng, basis):
    folds = _folds(rng, basis, 4)
    folds.append(Stats.zeros(basis.n_basis, 2))      # a fold without the segment
    total = Stats.zeros(basis.n_basis, 2)
    for f in folds:
        total.add(f)
    got = leave_one_out_errors(folds, total, 1e-6)
    for k, f in enumerate(folds[:-1]):
        train = total.minus(f)
        want = evaluate(ridge_solve(train.A, train.b, ridge_for(train.A, 1e-6)), f)
        assert got[k] == pytest.approx(want, rel=1e-9)
    assert math.isnan(got[-1])


def test_draw_scores_equal_the_direct_refits(rng, basis):
    folds = _folds(rng, basis, 6)
    mult = draws(6, 40, 0)
    got = draw_scores(folds, mult, 1e-6, edf=4.0)
    q = np.array([f.q for f in folds])
    sw = np.array([f.sw for f in folds])
    for i, m in enumerate(mult):
        w = _direct(folds, m, 1e-6)
        per = np.array([w @ f.A @ w - 2.0 * w @ f.b for f in folds])
        e = float(m @ per)
        assert got["paper"][i] == pytest.approx(e, rel=1e-9)
        assert got["bic"][i] == pytest.approx(bic(e + m @ q, m @ q, m @ sw, 4.0), rel=1e-9)
        oob = m == 0
        if oob.any():
            assert got["heldout"][i] == pytest.approx(float((per + q)[oob].sum()), rel=1e-9)
        else:
            assert math.isnan(got["heldout"][i])

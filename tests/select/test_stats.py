"""Fig. 2: the literal loop, the batch path and the solve, against independent computations."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.model.basis import Basis
from sas_pipe.model.stats import (
    Stats,
    batch_stats,
    returns,
    segment_rewards,
    sequential_stats,
    solve,
)

from .conftest import random_demo

RHO = 0.95


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


@pytest.mark.parametrize("method", ["dense", "banded", "live"])
@pytest.mark.parametrize("kind", ["rbf", "linear"])
def test_sequential_equals_batch(rng, small_rbf, method, kind):
    basis = small_rbf if kind == "rbf" else Basis.linear(small_rbf.columns)
    for T in (1, 2, 17, 150):
        X, a, r = random_demo(rng, basis, T)
        cols, vals = basis.band(X)
        seq = sequential_stats(basis.dense(X), a, r, RHO)
        fast = batch_stats(cols, vals, basis.n_basis, a, r, RHO, method)
        for name in ("A", "b", "z", "c", "d"):
            assert rel(getattr(fast, name), getattr(seq, name)) < 1e-9, (name, T)
        for name in ("q", "y", "sw"):
            assert abs(getattr(fast, name) - getattr(seq, name)) <= 1e-9 * max(
                1.0, abs(getattr(seq, name))), (name, T)
        assert fast.n == seq.n == T
        s1, s2 = solve(seq, 1e-8), solve(fast, 1e-8)
        # Relative to the size of the terms the errors are differences of (w'b ~ q, d): on a
        # segment shorter than the basis the fit interpolates and e_policy is ~0 +- rounding.
        assert abs(s1.e_value - s2.e_value) <= 1e-9 * max(abs(s1.e_value), seq.q)
        assert abs(s1.e_policy - s2.e_policy) <= 1e-9 * max(abs(s1.e_policy), seq.d.sum())


def test_live_accumulation_of_a_trajectory_that_reaches_few_functions(rng):
    """A smooth walk over part of each range: most functions are never activated; the live
    accumulation (the default) equals the literal loop, dead rows and all, with the uniform
    policy statistics too."""
    names = ["s.x.a", "s.x.b", "s.x.c"]
    small_rbf = Basis.rbf(names, {c: (0.0, 1.0) for c in names}, n_rbf=90)
    T = 60
    X = np.clip(0.3 + np.cumsum(rng.normal(0, 0.01, (T, 3)), axis=0), 0.0, 1.0)
    X[rng.random(X.shape) < 0.05] = np.nan
    a, r = rng.normal(size=(T, 2)), rng.normal(size=T)
    cols, vals = small_rbf.band(X)
    Phi = small_rbf.dense(X)
    dead = ~(Phi != 0).any(axis=0)
    assert dead.sum() > small_rbf.n_basis // 2
    seq = sequential_stats(Phi, a, r, RHO)
    fast = batch_stats(cols, vals, small_rbf.n_basis, a, r, RHO, "live", "uniform")
    for name in ("A", "b", "z", "c", "d"):
        assert rel(getattr(fast, name), getattr(seq, name)) < 1e-12, name
    assert not fast.A[dead].any() and not fast.A[:, dead].any() and not fast.b[dead].any()
    np.testing.assert_allclose(fast.Ap, Phi.T @ Phi, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fast.cp, Phi.T @ a, rtol=1e-12, atol=1e-12)


def test_one_sample_known_answer():
    # One sample: A = phi phi^T, b = r phi, z = phi, c = phi a^T, d = a^2, R = r.
    phi = np.array([[2.0, 1.0]])
    s = sequential_stats(phi, np.array([[3.0]]), np.array([5.0]), RHO)
    np.testing.assert_array_equal(s.A, [[4.0, 2.0], [2.0, 1.0]])
    np.testing.assert_array_equal(s.b, [10.0, 5.0])
    np.testing.assert_array_equal(s.c, [[6.0], [3.0]])
    assert s.d[0] == 9.0 and s.q == 25.0 and s.y == 5.0 and s.sw == 1.0


def test_two_samples_known_answer():
    # Returns to the end: R = (r0 + r1, r1); weights (rho, 1).
    Phi = np.array([[1.0], [1.0]])
    s = sequential_stats(Phi, np.zeros((2, 1)), np.array([1.0, 2.0]), 0.5)
    assert s.A[0, 0] == 1.5
    assert s.b[0] == 0.5 * 3.0 + 2.0
    assert s.q == 0.5 * 9.0 + 4.0


def test_rewards_and_returns():
    np.testing.assert_array_equal(segment_rewards(3), [-1.0, -1.0, 999.0])
    np.testing.assert_array_equal(returns(segment_rewards(3)), [997.0, 998.0, 999.0])
    assert segment_rewards(0).shape == (0,)


@pytest.mark.parametrize("kind", ["rbf", "linear"])
def test_summed_fit_equals_weighted_lstsq(rng, small_rbf, kind):
    """Summing per-demo statistics and solving once == one weighted least-squares solve over all
    demonstrations' samples, each weighted rho^(T_d-1-j) relative to its own last sample."""
    basis = small_rbf if kind == "rbf" else Basis.linear(small_rbf.columns)
    total = Stats.zeros(basis.n_basis, 2)
    rows, targets, acts, wts = [], [], [], []
    for T in (80, 45, 120, 60):
        X, a, r = random_demo(rng, basis, T)
        cols, vals = basis.band(X)
        total.add(batch_stats(cols, vals, basis.n_basis, a, r, RHO))
        Phi = basis.dense(X)
        R = np.array([r[j:].sum() for j in range(T)])       # returns, computed directly
        w = np.array([RHO ** (T - 1 - j) for j in range(T)])
        rows.append(Phi), targets.append(R), acts.append(a), wts.append(w)
    Phi, R, a, w = map(np.concatenate, (rows, targets, acts, wts))
    sw = np.sqrt(w)
    w_ls = np.linalg.lstsq(Phi * sw[:, None], R * sw, rcond=None)[0]
    wpi_ls = np.linalg.lstsq(Phi * sw[:, None], a * sw[:, None], rcond=None)[0]
    sol = solve(total, ridge=0.0)
    assert not sol.singular
    assert rel(sol.w, w_ls) < 1e-7
    assert rel(sol.w_pi, wpi_ls) < 1e-7
    # e_value is the weighted squared error without the sum of w R^2; e_policy the full one.
    e_direct = float(w @ (Phi @ w_ls - R) ** 2 - w @ R ** 2)
    ep_direct = float((w[:, None] * (Phi @ wpi_ls - a) ** 2).sum())
    assert abs(sol.e_value - e_direct) <= 1e-9 * abs(e_direct)
    assert abs(sol.e_policy - ep_direct) <= 1e-7 * abs(ep_direct)
    assert abs(sol.rss - float(w @ (Phi @ w_ls - R) ** 2)) <= 1e-6 * abs(e_direct)


def test_short_segment_is_singular_and_solved_with_ridge(rng, small_rbf):
    X, a, r = random_demo(rng, small_rbf, 5)    # 5 samples, 25 basis functions
    cols, vals = small_rbf.band(X)
    sol = solve(batch_stats(cols, vals, small_rbf.n_basis, a, r, RHO), ridge=1e-8)
    assert sol.singular and sol.rank <= 5 and sol.ridge_abs > 0
    assert np.all(np.isfinite(sol.w)) and np.isfinite(sol.e_value)

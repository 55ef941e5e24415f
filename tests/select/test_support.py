"""Fits over the basis functions the training data supports (`--basis-support data`): which
functions are kept, the fit over them against a direct solve on the kept columns, the held-out
folds' own supports, the stored support, and `all` (every function, the paper's fit)."""

from __future__ import annotations

import json

import numpy as np
import polars as pl
import pytest

from sas_pipe.artifacts import selection as O
from sas_pipe.engine import EngineConfig
from sas_pipe.model.basis import Basis
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.criteria import heldout_scores
from sas_pipe.model.stats import (
    PolicyBand,
    Stats,
    batch_stats,
    dense_from_band,
    fold_supports,
    returns,
    solve,
    supported,
    weights,
)
from sas_pipe.select.stage import select

ENG = EngineConfig(progress=False)
RHO = 0.9


def _basis() -> Basis:
    """One variable on [0, 1], 10 RBFs (spacing 1/9, truncated at 3 spacings) + a constant."""
    return Basis.rbf(["s.x.a"], {"s.x.a": (0.0, 1.0)}, n_rbf=10)


def _reached(basis: Basis, X: np.ndarray) -> np.ndarray:
    """The functions some row of X activates, from the tiling's definition alone: RBF i
    (centre i delta) is non-zero at x when |x - i delta| < 3 delta; the constant always."""
    m = basis.n_per_var[0]
    delta = 1.0 / (m - 1)
    x = X[:, 0][~np.isnan(X[:, 0])]
    hit = [i for i in range(m) if np.any(np.abs(x - i * delta) < 3 * delta)]
    return np.array(hit + [m])


def _demo(rng, lo: float, hi: float, T: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    X = np.sort(rng.uniform(lo, hi, size=(T, 1)), axis=0)
    return X, rng.normal(size=(T, 2)), -np.ones(T) + np.eye(T)[-1] * 1000.0


def _stats(basis: Basis, demos, policy: Basis | None = None,
           weighting: str = "rho") -> Stats:
    total = Stats.zeros(basis.n_basis, 2, None if policy is None else policy.n_basis)
    for X, a, r in demos:
        cols, vals = basis.band(X)
        band = None if policy is None else PolicyBand(*policy.band(X), policy.n_basis)
        total.add(batch_stats(cols, vals, basis.n_basis, a, r, RHO, "live", weighting, band))
    return total


def _rows(basis: Basis, demos, keep: np.ndarray):
    """(Phi over the kept columns, returns, actions, rho weights) of the demonstrations."""
    Phi = np.vstack([basis.dense(X)[:, keep] for X, _, _ in demos])
    R = np.concatenate([returns(r) for _, _, r in demos])
    a = np.vstack([a for _, a, _ in demos])
    w = np.concatenate([weights(len(r), RHO) for _, _, r in demos])
    return Phi, R, a, w


def test_a_function_no_sample_reaches_is_not_kept(rng):
    basis = _basis()
    demos = [_demo(rng, 0.0, 0.3, 25), _demo(rng, 0.05, 0.25, 18)]
    s = _stats(basis, demos)
    keep = supported(s.A)
    np.testing.assert_array_equal(keep, _reached(basis, np.vstack([X for X, _, _ in demos])))
    assert 0 < len(keep) < basis.n_basis and keep[-1] == basis.n_basis - 1


def test_the_kept_function_fit_is_the_least_squares_fit_on_the_kept_columns(rng):
    """Ridge 0: with the unreached functions gone the system is well posed, and the fit is
    numpy.linalg.lstsq on the rho-weighted kept columns; rank, singular and n_kept are of the
    kept functions. The paper's fit over every function is singular on the same data."""
    basis = _basis()
    demos = [_demo(rng, 0.0, 0.3, 25), _demo(rng, 0.05, 0.25, 18)]
    s = _stats(basis, demos)
    keep = supported(s.A)
    sol = solve(s, 0.0, support="data")
    Phi, R, a, w = _rows(basis, demos, keep)
    sq = np.sqrt(w)[:, None]
    w_ls = np.linalg.lstsq(Phi * sq, R * sq[:, 0], rcond=None)[0]
    wpi_ls = np.linalg.lstsq(Phi * sq, a * sq, rcond=None)[0]
    assert sol.n_kept == len(keep) and sol.rank == len(keep) and not sol.singular
    np.testing.assert_array_equal(sol.support, keep)
    np.testing.assert_allclose(sol.w[keep], w_ls, rtol=1e-7, atol=1e-7 * np.abs(w_ls).max())
    np.testing.assert_allclose(sol.w_pi[keep], wpi_ls, rtol=1e-7,
                               atol=1e-7 * np.abs(wpi_ls).max())
    dropped = np.setdiff1d(np.arange(basis.n_basis), keep)
    assert (sol.w[dropped] == 0).all() and (sol.w_pi[dropped] == 0).all()
    pred = Phi @ w_ls
    assert sol.e_value == pytest.approx(float(w @ (pred * pred - 2 * R * pred)), rel=1e-9)
    paper = solve(s, 0.0, support="all")
    assert paper.n_kept == basis.n_basis and paper.singular and paper.rank == sol.rank


def test_with_a_ridge_the_fit_is_the_direct_ridge_solve_on_the_kept_columns(rng):
    """The ridge stays relative to the declared basis' mean diagonal (trace / n_basis), so the
    weights are the fit over every function's, where the unreached ones get 0 anyway."""
    basis = _basis()
    demos = [_demo(rng, 0.0, 0.3, 25)]
    s = _stats(basis, demos)
    keep = supported(s.A)
    Phi, R, _, w = _rows(basis, demos, keep)
    G = (Phi * w[:, None]).T @ Phi
    lam = 1e-3 * np.trace(G) / basis.n_basis
    direct = np.linalg.solve(G + lam * np.eye(len(keep)), (Phi * w[:, None]).T @ R)
    sol = solve(s, 1e-3, support="data")
    np.testing.assert_allclose(sol.w[keep], direct, rtol=1e-9)
    assert sol.ridge_abs == pytest.approx(lam, rel=1e-12)
    np.testing.assert_allclose(solve(s, 1e-3, support="all").w, sol.w, rtol=1e-8, atol=1e-10)


def test_each_held_out_fold_keeps_only_what_its_training_folds_reach(rng):
    """Fold 2 alone reaches the functions above 0.45: they are kept for the fits of folds 0
    and 1 (fold 2 trains them) and not for fold 2's own fit."""
    basis = _basis()
    ranges = [(0.0, 0.3), (0.05, 0.3), (0.0, 0.6)]
    demos = [[_demo(rng, lo, hi, 20)] for lo, hi in ranges]
    folds = [_stats(basis, d) for d in demos]
    sup = fold_supports(folds)
    X = [d[0][0] for d in demos]
    np.testing.assert_array_equal(sup[2][0], _reached(basis, np.vstack(X[:2])))
    np.testing.assert_array_equal(sup[0][0], _reached(basis, np.vstack(X[1:])))
    only_fold2 = np.setdiff1d(_reached(basis, X[2]), _reached(basis, np.vstack(X[:2])))
    assert len(only_fold2) > 0
    assert not np.isin(only_fold2, sup[2][0]).any() and np.isin(only_fold2, sup[0][0]).all()
    assert all(kp is None for _, kp in sup)


@pytest.mark.parametrize("weighting, policy", [("rho", None), ("uniform", None),
                                               ("uniform", "linear"), ("rho", "linear")])
def test_held_out_error_is_the_refit_on_the_training_folds_kept_columns(rng, weighting, policy):
    """The held-out value error with per-fold supports: for each fold, the ridge fit to the
    other folds' rows over the columns they reach, its weighted squared return error summed
    over the fold's rows (every policy layout: one solve with the policy, the batched value
    solves, a policy in its own basis)."""
    basis = _basis()
    pol = None if policy is None else Basis.linear(basis.columns)
    ranges = [(0.0, 0.3), (0.05, 0.35), (0.0, 0.6)]
    demos = [[_demo(rng, lo, hi, 20)] for lo, hi in ranges]
    folds = [_stats(basis, d, pol, weighting) for d in demos]
    total = folds[0].zeros_like()
    for f in folds:
        total.add(f)
    ridge = 1e-4
    shared = weighting == "rho" and pol is not None   # the value solved as without it
    held = heldout_scores(folds, total, ridge, (ridge,), shared, support="data")
    expect = 0.0
    for k in range(3):
        train = [d for j, dd in enumerate(demos) if j != k for d in dd]
        keep = _reached(basis, np.vstack([X for X, _, _ in train]))
        Phi, R, _, w = _rows(basis, train, keep)
        G = (Phi * w[:, None]).T @ Phi
        full_trace = sum(np.trace(f.A) for j, f in enumerate(folds) if j != k)
        lam = ridge * full_trace / basis.n_basis
        wk = np.linalg.solve(G + lam * np.eye(len(keep)), (Phi * w[:, None]).T @ R)
        P, Rk, _, wt = _rows(basis, demos[k], keep)
        expect += float(wt @ (Rk - P @ wk) ** 2)
    assert held.value == pytest.approx(expect, rel=1e-8)
    assert heldout_scores(folds, total, ridge, (ridge,), shared).value == pytest.approx(
        expect, rel=1e-6)


def test_a_policy_in_its_own_basis_keeps_its_own_support(rng):
    basis = _basis()
    pol = Basis.linear(["s.x.a"])
    X, a, r = _demo(rng, 0.0, 0.3, 20)
    X[:] = np.nan            # a sensor with no reading: its linear column is 0 throughout
    s = _stats(basis, [(X, a, r)], pol, "uniform")
    sol = solve(s, 1e-6, support="data")
    np.testing.assert_array_equal(sol.support, [basis.n_basis - 1])
    np.testing.assert_array_equal(sol.policy_support, [1])
    assert sol.w_pi.shape == (2, 2) and (sol.w_pi[0] == 0).all()
    np.testing.assert_allclose(sol.w_pi[1], a.mean(axis=0), rtol=1e-5)


# --- the stored support ------------------------------------------------------------------------

def test_basis_json_round_trip_with_support_and_files_of_before():
    basis = _basis()
    kept = basis.with_support([0, 1, 2, 10])
    back = Basis.from_json(kept.to_json())
    assert back == kept and back.support == (0, 1, 2, 10) and back.n_kept == 4
    assert json.loads(kept.to_json())["support"] == [0, 1, 2, 10]
    # a description without the key (every file written before it) keeps every function
    old = json.loads(basis.to_json())
    assert "support" not in old
    assert Basis.from_dict(old).support is None and Basis.from_dict(old).n_kept == 11
    # every function kept is the basis as it was: the same description, byte for byte
    assert basis.with_support(range(11)).to_json() == basis.to_json()
    with pytest.raises(ValueError, match="ascending"):
        basis.with_support([3, 2])
    with pytest.raises(ValueError, match="ascending"):
        basis.with_support([0, 11])


def test_a_dropped_function_contributes_nothing_and_is_reported_off_support(rng):
    basis = Basis.rbf(["s.x.a", "s.x.b"], {"s.x.a": (0, 1), "s.x.b": (0, 1)}, n_rbf=20)
    keep = np.arange(0, basis.n_basis, 2)            # every other function, the constant too
    kept = basis.with_support(keep)
    X = rng.uniform(-0.1, 1.1, size=(50, 2))
    X[rng.random(X.shape) < 0.1] = np.nan
    full, mine = basis.dense(X), kept.dense(X)
    np.testing.assert_array_equal(mine[:, keep], full[:, keep])
    assert (np.delete(mine, keep, axis=1) == 0).all()
    # the banded form gives the same matrix (the accumulation's path)
    np.testing.assert_array_equal(dense_from_band(*kept.band(X), basis.n_basis), mine)
    dropped = np.delete(np.arange(basis.n_basis), keep)
    np.testing.assert_array_equal(kept.off_support(X), (full[:, dropped] != 0).any(axis=1))
    assert not basis.off_support(X).any()
    # only the constant kept: its column stays 1
    const = basis.with_support([basis.n_basis - 1])
    assert (const.dense(X)[:, -1] == 1).all() and (const.dense(X)[:, :-1] == 0).all()


def test_fit_features_value_and_policy_use_the_support(rng):
    basis = _basis()
    keep = np.array([0, 1, 2, 3, 10])
    w = rng.normal(size=basis.n_basis)               # weights on dropped functions too
    wp = rng.normal(size=(basis.n_basis, 2))
    fit = O.Fit("approach", "X", "navigation", basis.with_support(keep),
                ("a.navigation.speed", "a.navigation.turn"), w, wp)
    loaded = O.Fits({("approach", "X"): fit})
    row = O.fits_frame([fit]).row(0, named=True)
    assert Basis.from_json(row["basis"]).support == tuple(keep)
    df = pl.DataFrame({"s.x.a": rng.uniform(0, 1, 30)})
    Phi = basis.dense(df.to_numpy())[:, keep]
    np.testing.assert_allclose(loaded[("approach", "X")].value(df), Phi @ w[keep], rtol=1e-12)
    np.testing.assert_allclose(fit.policy(df), Phi @ wp[keep], rtol=1e-12)


# --- the stage ---------------------------------------------------------------------------------

def test_stage_support_is_the_functions_the_segments_rows_reach(synthetic_run):
    """Each fit's stored support is exactly the functions the segment's rows of every table
    activate (recomputed from the tables), its weights are 0 elsewhere, rank_A is of those
    functions; `all` keeps every function, stores no support and selects the same."""
    run, lib, _ = synthetic_run
    cfg = SelectConfig(abstractions=lib, n_rbf=40, trends=False)
    data = select(run, cfg, ENG)
    sel, fits = data.selection, O.load_fits(run)
    assert O.load_summary(run)["config"]["basis_support"] == "data"
    tables = pl.concat([pl.read_parquet(p) for p in sorted((run / "features").glob("*.parquet"))])
    dropped_any = False
    for r in sel.filter(pl.col("n_samples") > 0).iter_rows(named=True):
        fit = fits[(r["segment"], r["abstraction"])]
        rows = tables.filter(pl.col("segment") == r["segment"])
        declared = fit.basis.with_support(None)
        reach = np.flatnonzero((declared.dense(rows.select(declared.columns).to_numpy()) != 0)
                               .any(axis=0))
        kept = np.arange(declared.n_basis) if fit.basis.support is None else fit.basis.support
        np.testing.assert_array_equal(kept, reach)
        assert r["n_kept"] == len(reach) and r["rank_A"] <= r["n_kept"]
        assert r["singular"] == (r["rank_A"] < r["n_kept"])
        assert (np.delete(fit.w_value, reach) == 0).all()
        dropped_any |= len(reach) < declared.n_basis
    assert dropped_any
    paper = select(run, cfg.replace(basis_support="all"), ENG)
    assert not paper.up_to_date                     # the setting is part of the config
    sel_all, fits_all = paper.selection, O.load_fits(run)
    assert O.load_summary(run)["config"]["basis_support"] == "all"
    assert all(f.basis.support is None for f in fits_all.values())
    assert (sel_all.filter(pl.col("n_samples") > 0)["n_kept"]
            == sel_all.filter(pl.col("n_samples") > 0)["n_basis"]).all()
    for c in ("rank", "selected", "rank_A", "eligible", "win_rate_heldout"):
        assert sel_all[c].equals(sel[c]), c
    np.testing.assert_allclose(sel_all["heldout"].to_numpy(), sel["heldout"].to_numpy(),
                               rtol=1e-6)
    assert paper.chosen == data.chosen


def test_basis_support_is_checked():
    from sas_pipe.errors import ConfigError

    with pytest.raises(ConfigError, match="basis_support"):
        SelectConfig(basis_support="some")
    assert SelectConfig().basis_support == "data"


def test_a_linear_basis_dense_is_its_banded_form_bit_for_bit(rng):
    """`dense` of a linear basis puts the values in place without the banded form: the same
    bits as `dense_from_band(band(X))`, nulls, infinities, -0.0 and a dropped constant
    included."""
    from sas_pipe.model.stats import dense_from_band

    X = rng.normal(size=(40, 4))
    X[rng.random(X.shape) < 0.2] = np.nan
    X[0] = [np.inf, -np.inf, -0.0, 0.0]
    for support in (None, (0, 2, 4), (1, 3)):
        b = Basis.linear(["a", "b", "c", "d"]).with_support(support)
        want = dense_from_band(*b.band(X), b.n_basis)
        got = b.dense(X)
        assert got.dtype == want.dtype and got.tobytes() == want.tobytes(), support


def test_held_out_folds_sharing_a_support_and_the_policy_grid_are_the_direct_refits(rng):
    """Four folds, three sharing their training support (batched together) and one whose
    training folds reach less: each fold's value error and the policy's error at every ridge
    of the grid (uniform weights, a linear policy in its own basis, over the functions its
    training folds reach) are those of direct ridge solves on the training rows
    (numpy.linalg.solve), and the grouped factorisations give the fold-by-fold numbers bit
    for bit."""
    from sas_pipe.model import batched

    basis = _basis()
    pol = Basis.linear(basis.columns)
    ranges = [(0.0, 0.3), (0.05, 0.35), (0.0, 0.32), (0.0, 0.7)]
    demos = [[_demo(rng, lo, hi, 20)] for lo, hi in ranges]
    folds = [_stats(basis, d, pol, "uniform") for d in demos]
    total = folds[0].zeros_like()
    for f in folds:
        total.add(f)
    ridge, grid = 1e-4, (1e-6, 1e-3, 1e-1)
    sup = fold_supports(folds)
    assert len({s.tobytes() for s, _ in sup[:3]}) == 1 and len(sup[3][0]) < len(sup[0][0])
    held = heldout_scores(folds, total, ridge, grid, False, support="data")
    expect_pol = np.zeros(len(grid))
    for k in range(4):
        train = [d for j, dd in enumerate(demos) if j != k for d in dd]
        keep = _reached(basis, np.vstack([X for X, _, _ in train]))
        Phi, R, _, w = _rows(basis, train, keep)
        lam = ridge * sum(np.trace(f.A) for j, f in enumerate(folds) if j != k) / basis.n_basis
        wk = np.linalg.solve((Phi * w[:, None]).T @ Phi + lam * np.eye(len(keep)),
                             (Phi * w[:, None]).T @ R)
        P, Rk, _, wt = _rows(basis, demos[k], keep)
        assert held.value_folds[k] == pytest.approx(float(wt @ (Rk - P @ wk) ** 2), rel=1e-8)
        Psi = np.vstack([pol.dense(X) for X, _, _ in train])
        act = np.vstack([a for _, a, _ in train])
        Xk, ak, _ = demos[k][0]
        for g, r in enumerate(grid):
            lam_p = r * np.trace(Psi.T @ Psi) / pol.n_basis
            W = np.linalg.solve(Psi.T @ Psi + lam_p * np.eye(pol.n_basis), Psi.T @ act)
            expect_pol[g] += float(((ak - pol.dense(Xk) @ W) ** 2).sum())
    np.testing.assert_allclose(held.policy, expect_pol, rtol=1e-8)
    one_by_one = []
    p = basis.n_basis
    for k, (idx, _) in enumerate(sup):
        sub = np.ix_(idx, idx)
        scale = float((np.diagonal(total.A) - np.diagonal(folds[k].A)).sum()) / p
        w = batched.ridge_solves((total.A[sub] - folds[k].A[sub])[None],
                                 (total.b[idx] - folds[k].b[idx])[None],
                                 np.array([ridge * scale]))[0]
        Af = folds[k].A[sub]
        one_by_one.append(float(w @ Af @ w - 2.0 * w @ folds[k].b[idx] + folds[k].q))
    got = batched.leave_one_out_errors(folds, total, ridge, [s for s, _ in sup])
    assert got.tobytes() == np.array(one_by_one).tobytes()

"""The policy fit's sample weighting (SelectConfig.policy_weighting): uniform vs the paper's rho.

Known answers against numpy.linalg.lstsq on small weighted problems; the value fit and the
paper's e_policy must not depend on the option; the held-out policy error follows the policy's
own weighting; the stage writes what the option asked for."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from sas_pipe.errors import ConfigError
from sas_pipe.model.basis import Basis
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.criteria import heldout_scores
from sas_pipe.model.stats import Stats, batch_stats, solve

from .conftest import random_demo

RHO = 0.9


def _demos(rng, basis, lengths=(30, 18, 41)):
    out = []
    for T in lengths:
        X, a, r = random_demo(rng, basis, T)
        out.append((X, a, r))
    return out


def _total(basis, demos, weighting, method="dense"):
    total = Stats.zeros(basis.n_basis, 2)
    for X, a, r in demos:
        cols, vals = basis.band(X)
        total.add(batch_stats(cols, vals, basis.n_basis, a, r, RHO, method, weighting))
    return total


@pytest.mark.parametrize("method", ["dense", "banded", "live"])
def test_uniform_policy_is_unweighted_lstsq(rng, small_rbf, method):
    basis = Basis.linear(small_rbf.columns) if method == "dense" else small_rbf
    demos = _demos(rng, basis)
    sol = solve(_total(basis, demos, "uniform", method), ridge=0.0)
    Phi = np.vstack([basis.dense(X) for X, _, _ in demos])
    a = np.vstack([a for _, a, _ in demos])
    w_ls = np.linalg.lstsq(Phi, a, rcond=None)[0]
    np.testing.assert_allclose(sol.w_pi, w_ls, rtol=1e-7, atol=1e-9)


def test_rho_policy_is_rho_weighted_lstsq_and_differs_from_uniform(rng, small_rbf):
    basis = Basis.linear(small_rbf.columns)
    demos = _demos(rng, basis)
    Phi = np.vstack([basis.dense(X) for X, _, _ in demos])
    a = np.vstack([a for _, a, _ in demos])
    w = np.concatenate([RHO ** np.arange(len(X) - 1, -1, -1.0) for X, _, _ in demos])
    sw = np.sqrt(w)
    w_rho = np.linalg.lstsq(Phi * sw[:, None], a * sw[:, None], rcond=None)[0]
    w_uni = np.linalg.lstsq(Phi, a, rcond=None)[0]
    rho_sol = solve(_total(basis, demos, "rho"), ridge=0.0)
    uni_sol = solve(_total(basis, demos, "uniform"), ridge=0.0)
    np.testing.assert_allclose(rho_sol.w_pi, w_rho, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(uni_sol.w_pi, w_uni, rtol=1e-7, atol=1e-9)
    assert np.abs(w_rho - w_uni).max() > 1e-3    # the option changes the answer
    # The value fit and the paper's (rho-weighted) e_policy formula are the same either way.
    # (to rounding: with rho the value and the policy are one joint solve)
    np.testing.assert_allclose(rho_sol.w, uni_sol.w, rtol=1e-12, atol=1e-12)
    assert abs(rho_sol.e_value - uni_sol.e_value) <= 1e-12 * abs(rho_sol.e_value)
    ep_direct = float((w[:, None] * (Phi @ w_uni - a) ** 2).sum())
    assert abs(uni_sol.e_policy - ep_direct) <= 1e-7 * ep_direct


def test_uniform_policy_ridge_known_answer(rng, small_rbf):
    # (Phi'Phi + lam I) w = Phi'a with lam relative to the policy's own mean diagonal.
    basis = Basis.linear(small_rbf.columns)
    demos = _demos(rng, basis)
    Phi = np.vstack([basis.dense(X) for X, _, _ in demos])
    a = np.vstack([a for _, a, _ in demos])
    G = Phi.T @ Phi
    lam = 0.1 * np.trace(G) / G.shape[0]
    # ridge as an augmented least-squares problem, solved by lstsq
    aug = np.vstack([Phi, np.sqrt(lam) * np.eye(G.shape[0])])
    rhs = np.vstack([a, np.zeros((G.shape[0], a.shape[1]))])
    w_ls = np.linalg.lstsq(aug, rhs, rcond=None)[0]
    sol = solve(_total(basis, demos, "uniform"), ridge=0.0, policy_ridge=0.1)
    np.testing.assert_allclose(sol.w_pi, w_ls, rtol=1e-8, atol=1e-10)
    assert abs(sol.policy_ridge_abs - lam) <= 1e-12 * lam


def test_heldout_policy_error_is_uniformly_weighted(rng, small_rbf):
    basis = Basis.linear(small_rbf.columns)
    demos = _demos(rng, basis, (25, 31, 22, 40))
    folds = []
    for X, a, r in demos:
        cols, vals = basis.band(X)
        folds.append(batch_stats(cols, vals, basis.n_basis, a, r, RHO, "dense", "uniform"))
    total = Stats.zeros(basis.n_basis, 2)
    for f in folds:
        total.add(f)
    held = heldout_scores(folds, total, 1e-8, (0.0,))
    expect = 0.0
    for i, (X, a, _) in enumerate(demos):
        Phi_tr = np.vstack([basis.dense(Y) for j, (Y, _, _) in enumerate(demos) if j != i])
        a_tr = np.vstack([b for j, (_, b, _) in enumerate(demos) if j != i])
        w_ls = np.linalg.lstsq(Phi_tr, a_tr, rcond=None)[0]
        expect += float(((basis.dense(X) @ w_ls - a) ** 2).sum())
    assert abs(held.policy[0] - expect) <= 1e-7 * expect


def test_bad_policy_weighting_rejected():
    with pytest.raises(ConfigError, match="policy_weighting"):
        SelectConfig(policy_weighting="flat")


def test_stage_fits_follow_the_option(synthetic_run):
    from sas_pipe.artifacts.selection import load_fits, load_selection
    from sas_pipe.select.stage import select

    run, lib, _ = synthetic_run
    out = {}
    for weighting in ("rho", "uniform"):
        select(run, SelectConfig(abstractions=lib, policy_weighting=weighting, trends=False,
                                 bootstrap_draws=0))
        out[weighting] = (load_selection(run), load_fits(run))
    (s_rho, f_rho), (s_uni, f_uni) = out["rho"], out["uniform"]
    # the value side and the choice do not move; the policies do
    np.testing.assert_allclose(s_rho["e_value"].to_numpy(), s_uni["e_value"].to_numpy(),
                               rtol=1e-10)
    assert (s_rho.filter(pl.col("selected"))["abstraction"].to_list()
            == s_uni.filter(pl.col("selected"))["abstraction"].to_list())
    moved = [k for k in f_rho if not np.allclose(f_rho[k].w_policy, f_uni[k].w_policy)]
    assert moved

"""The policy fitted in a basis of its own (SelectConfig.policy_basis): the policy against a
closed-form weighted ridge on its own features, the value fit and every criterion unchanged,
the default output unchanged, fits.parquet's round trip, the bad option as one line."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.artifacts import selection as O
from sas_pipe.cli import main
from sas_pipe.errors import ConfigError
from sas_pipe.model.basis import Basis
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.criteria import heldout_scores
from sas_pipe.model.stats import PolicyBand, Stats, batch_stats, sequential_stats, solve

from .conftest import random_demo
from .test_cli import one_line_error, run, select_run

RHO = 0.9
LENGTHS = (30, 18, 41, 25)


def _demos(rng, basis, lengths=LENGTHS):
    return [random_demo(rng, basis, T) for T in lengths]


def _stats(value: Basis, demos, weighting: str, policy: Basis | None = None) -> list[Stats]:
    """One Stats per demonstration, the policy in `policy`'s basis when given."""
    out = []
    for X, a, r in demos:
        cols, vals = value.band(X)
        band = None if policy is None else PolicyBand(*policy.band(X), policy.n_basis)
        out.append(batch_stats(cols, vals, value.n_basis, a, r, RHO, "banded", weighting,
                               band))
    return out


def _sum(folds: list[Stats]) -> Stats:
    total = folds[0].zeros_like()
    for f in folds:
        total.add(f)
    return total


def _sample_weights(demos, weighting: str) -> np.ndarray:
    if weighting == "uniform":
        return np.ones(sum(len(X) for X, _, _ in demos))
    return np.concatenate([RHO ** np.arange(len(X) - 1, -1, -1.0) for X, _, _ in demos])


@pytest.mark.parametrize("weighting", ["uniform", "rho"])
def test_own_policy_basis_is_the_weighted_ridge_on_its_features(rng, small_rbf, weighting):
    linear = Basis.linear(small_rbf.columns)
    demos = _demos(rng, small_rbf)
    own = solve(_sum(_stats(small_rbf, demos, weighting, linear)), 1e-8, policy_ridge=0.1)
    plain = solve(_sum(_stats(small_rbf, demos, weighting)), 1e-8, policy_ridge=0.1)
    # the policy: (Psi'W Psi + lam I)^-1 Psi'W a on the linear features, lam relative to the
    # mean diagonal of Psi'W Psi, as an augmented least-squares problem
    Psi = np.vstack([linear.dense(X) for X, _, _ in demos])
    a = np.vstack([a for _, a, _ in demos])
    sw = np.sqrt(_sample_weights(demos, weighting))
    G = (Psi * sw[:, None] ** 2).T @ Psi
    lam = 0.1 * np.trace(G) / G.shape[0]
    aug = np.vstack([Psi * sw[:, None], np.sqrt(lam) * np.eye(linear.n_basis)])
    rhs = np.vstack([a * sw[:, None], np.zeros((linear.n_basis, a.shape[1]))])
    w_ls = np.linalg.lstsq(aug, rhs, rcond=None)[0]
    assert own.w_pi.shape == (linear.n_basis, 2)
    np.testing.assert_allclose(own.w_pi, w_ls, rtol=1e-8, atol=1e-10)
    assert abs(own.policy_ridge_abs - lam) <= 1e-12 * lam
    # e_policy: measured on the policy's own statistics (its basis, its weights)
    direct = float((sw[:, None] ** 2 * (Psi @ own.w_pi - a) ** 2).sum())
    assert abs(own.e_policy - direct) <= 1e-7 * direct
    # the value side is the very same computation as without the option
    np.testing.assert_array_equal(own.w, plain.w)
    for k in ("e_value", "rss", "ridge_abs", "rank", "edf"):
        assert getattr(own, k) == getattr(plain, k), k


def test_batch_policy_statistics_equal_the_literal_loop(rng, small_rbf):
    linear = Basis.linear(small_rbf.columns)
    X, a, r = random_demo(rng, small_rbf, 37)
    seq = sequential_stats(small_rbf.dense(X), a, r, RHO, Psi=linear.dense(X))
    (fast,) = _stats(small_rbf, [(X, a, r)], "rho", linear)
    assert seq.own_policy_basis and fast.own_policy_basis
    for k in ("A", "b", "c", "d", "Ap", "cp", "dp"):
        np.testing.assert_allclose(getattr(fast, k), getattr(seq, k), rtol=1e-10, atol=1e-10)


def test_heldout_with_own_policy_basis(rng, small_rbf):
    linear = Basis.linear(small_rbf.columns)
    demos = _demos(rng, small_rbf)
    folds = _stats(small_rbf, demos, "uniform", linear)
    held = heldout_scores(folds, _sum(folds), 1e-8, (0.0,))
    plain_folds = _stats(small_rbf, demos, "uniform")
    assert held.value == heldout_scores(plain_folds, _sum(plain_folds), 1e-8, (0.0,)).value
    expect = 0.0     # leave one demonstration out, unweighted least squares on Psi
    for i, (X, a, _) in enumerate(demos):
        Psi_tr = np.vstack([linear.dense(Y) for j, (Y, _, _) in enumerate(demos) if j != i])
        a_tr = np.vstack([b for j, (_, b, _) in enumerate(demos) if j != i])
        w_ls = np.linalg.lstsq(Psi_tr, a_tr, rcond=None)[0]
        expect += float(((linear.dense(X) @ w_ls - a) ** 2).sum())
    assert abs(held.policy[0] - expect) <= 1e-7 * expect


def test_statistics_of_two_policy_layouts_do_not_mix(rng, small_rbf):
    linear = Basis.linear(small_rbf.columns)
    (own,) = _stats(small_rbf, _demos(rng, small_rbf, (12,)), "uniform", linear)
    with pytest.raises(ValueError, match="own basis"):
        Stats.zeros(small_rbf.n_basis, 2).add(own)
    with pytest.raises(ValueError, match="own basis"):
        own.minus(Stats.zeros(small_rbf.n_basis, 2))
    for s in (own.copy(), own.minus(own), own.zeros_like()):
        assert s.own_policy_basis and s.Ap.shape == (linear.n_basis, linear.n_basis)
        assert s.cp.shape == (linear.n_basis, 2)


# --- the stage ---------------------------------------------------------------------------------

VALUE_COLUMNS = ("e_value", "rss_value", "bic", "heldout", "edf_value", "ridge_abs", "rank_A",
                 "singular", "win_rate_paper", "win_rate_bic", "win_rate_heldout", "rank",
                 "selected", "score", "margin", "near_tie", "eligible", "flags")


def _select(run, lib, **kw):
    from sas_pipe.select.stage import select

    select(run, SelectConfig(abstractions=lib, n_rbf=40, trends=False, **kw))
    sel_dir = O.selection_dir(run)
    return (pl.read_parquet(sel_dir / O.SELECTION_FILE), pl.read_parquet(sel_dir / O.FITS_FILE),
            O.load_fits(run))


# (rho, 1e-8): the run without the option solves its value jointly with its policy
@pytest.mark.parametrize("weighting, policy_ridge", [("uniform", None), ("rho", None),
                                                      ("rho", 1e-8)])
def test_stage_policy_basis(synthetic_run, weighting, policy_ridge):
    run, lib, _ = synthetic_run
    kw = {"policy_weighting": weighting, "policy_ridge": policy_ridge}
    sel, fits, _ = _select(run, lib, policy_basis="same", **kw)
    # same is one basis: exactly what an explicit --policy-basis equal to --basis gives
    sel_same, fits_same, _ = _select(run, lib, policy_basis="rbf", **kw)
    assert sel.equals(sel_same) and fits.equals(fits_same)
    assert fits["policy_basis"].is_null().all()
    # a linear policy: the value fit and every criterion as before (bit for bit), the policy
    # linear
    sel_lin, fits_lin, loaded = _select(run, lib, policy_basis="linear", **kw)
    for c in VALUE_COLUMNS:
        assert sel_lin[c].equals(sel[c]), c
    for x, y in zip(fits_lin["w_value"].to_list(), fits["w_value"].to_list()):
        assert np.array_equal(np.array(x).view(np.int64), np.array(y).view(np.int64))
    assert fits_lin["basis"].equals(fits["basis"])
    for fit in loaded.values():
        # the declared linear basis; a column null throughout the segment is not kept
        assert fit.policy_basis.with_support(None) == Basis.linear(fit.basis.columns)
        assert fit.w_policy.shape == (len(fit.basis.columns) + 1, len(fit.motor_columns))
    if weighting == "rho":   # --basis linear's policy would be solved with its value
        return
    # the policy does not depend on the value basis: it is --basis linear's policy
    sel_l, _, linear_fits = _select(run, lib, basis="linear")
    for key, fit in loaded.items():
        np.testing.assert_allclose(fit.w_policy, linear_fits[key].w_policy, rtol=1e-12,
                                   atol=1e-12)
    for c in ("policy_ridge", "heldout_policy"):
        np.testing.assert_allclose(sel_lin[c].to_numpy(), sel_l[c].to_numpy(), rtol=1e-12)


def _fit(policy: Basis | None) -> O.Fit:
    cols = ("s.x.a", "s.x.b", "m.drive.speed")
    value = Basis.rbf(cols, {c: (0.0, 1.0) for c in cols}, n_rbf=12)
    pi = value if policy is None else policy
    w = np.arange(pi.n_basis * 2, dtype=float).reshape(pi.n_basis, 2) / 10
    return O.Fit("one", "sig", "drive", value, ("a.drive.speed", "a.drive.turn"),
                 np.linspace(0, 1, value.n_basis), w, policy)


def test_fits_parquet_round_trip_with_a_policy_basis(tmp_path):
    fit = _fit(Basis.linear(("s.x.a", "s.x.b", "m.drive.speed")))
    sel_dir = O.selection_dir(tmp_path)
    sel_dir.mkdir(parents=True)
    O.fits_frame([fit]).write_parquet(sel_dir / O.FITS_FILE)
    got = O.load_fits(tmp_path)[("one", "sig")]
    assert got.policy_basis == fit.policy_basis and got.basis == fit.basis
    rows = pl.DataFrame({"s.x.a": [0.1, 0.7, None], "s.x.b": [0.5, 0.2, 0.9],
                         "m.drive.speed": [0.0, 0.3, -0.2]})
    np.testing.assert_array_equal(got.policy(rows), fit.policy(rows))
    np.testing.assert_array_equal(got.value(rows), fit.value(rows))
    X = rows.to_numpy().astype(float)
    np.testing.assert_allclose(fit.policy(rows), fit.policy_basis.dense(X) @ fit.w_policy)


def test_fits_parquet_without_the_column_still_loads(tmp_path):
    """A fits.parquet written before the option existed: the policy in the value basis."""
    fit = _fit(None)
    sel_dir = O.selection_dir(tmp_path)
    sel_dir.mkdir(parents=True)
    O.fits_frame([fit]).drop("policy_basis").write_parquet(sel_dir / O.FITS_FILE)
    got = O.load_fits(tmp_path)[("one", "sig")]
    assert got.policy_basis is None and got.pi_basis == fit.basis
    np.testing.assert_array_equal(got.w_policy, fit.w_policy)


def test_bad_policy_basis_is_one_line(tmp_path):
    with pytest.raises(ConfigError, match="policy_basis"):
        SelectConfig(policy_basis="cubic")
    runp, lib = select_run(tmp_path)

    def sas_pipe(*args):   # through the main group, which makes click's usage errors one line
        return CliRunner().invoke(main, ["select", *map(str, args)])

    line = one_line_error(sas_pipe(runp, "--abstractions", lib, "--policy-basis", "cubic"),
                          "--policy-basis", "cubic")
    assert "same" in line and "linear" in line and "quadratic" in line
    one_line_error(sas_pipe(runp, "--abstractions", lib, "--config", "policy_basis=cubic"),
                   "policy_basis", "one of same, rbf, linear, quadratic")
    assert not (runp / "selection").exists()


def test_rbf_policy_basis_needs_declared_ranges(tmp_path):
    def edit(k, df, ranges):
        return df, {c: r for c, r in ranges.items() if c != "s.sig.v1"}
    runp, lib = select_run(tmp_path, edit=edit)
    one_line_error(run(runp, "--abstractions", lib, "--basis", "linear", "--policy-basis",
                       "rbf"), "s.sig.v1", "--policy-basis")

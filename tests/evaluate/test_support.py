"""A rollout computes the fit's features over the functions the fit kept (select's
--basis-support data) and counts the steps whose state activates a dropped one."""

from __future__ import annotations

import dataclasses

import numpy as np
import polars as pl

from sas_pipe.closedloop.rollout import leaves_support, rollout

from .conftest import policy_fit


def _frame(features: list[dict], columns) -> pl.DataFrame:
    return pl.DataFrame([{c: phi[c] for c in columns} for phi in features],
                        schema={c: pl.Float64 for c in columns})


def test_online_steps_off_the_support_are_those_the_offline_basis_finds(run_dir, demo):
    """From the start of the demonstration the fit was made on, the first state is a training
    sample: on the support. Every step's flag is what the stored basis says of the rollout's
    online features, and the value of those features through the fit is the fit's own
    (Fit.value, as the offline readers compute it) with the dropped functions at 0."""
    log, track = demo
    segment, fit = policy_fit(run_dir)
    assert fit.basis.support is not None and fit.basis.n_kept < fit.basis.n_basis
    res = rollout(log, track, segment, fit, horizon_factor=0.3)
    assert len(res.off_support) == len(res.actions) > 0
    assert not res.off_support[0]
    df = _frame(res.features, fit.state_columns)
    expect = fit.basis.off_support(df.select(fit.basis.columns).to_numpy())
    if fit.policy_basis is not None:
        expect |= fit.policy_basis.off_support(df.select(fit.policy_basis.columns).to_numpy())
    np.testing.assert_array_equal(res.off_support, expect)
    assert res.off_support_frac == float(np.mean(expect))
    Phi = fit.features(df)
    kept = fit.basis.kept_mask()
    assert (Phi[:, ~kept] == 0).all()
    np.testing.assert_allclose(fit.value(df), Phi[:, kept] @ fit.w_value[kept], rtol=1e-12)


def test_a_dropped_policy_function_contributes_nothing_online(run_dir, demo):
    """The policy's basis with one live column dropped: a large weight on it changes no
    action (the rollout is the one with weight 0 there), and every step that reads the
    column is off the support."""
    log, track = demo
    segment, fit = policy_fit(run_dir)
    pi = fit.pi_basis.with_support(None)
    start = log.spans[segment].first_step
    table = pl.read_parquet(run_dir / "features" / f"{log.demo_id}.parquet")
    row = table.filter(pl.col("step") == start).row(0, named=True)
    j = next(i for i, c in enumerate(pi.columns) if row[c] not in (None, 0.0))
    dropped = pi.with_support([i for i in range(pi.n_basis) if i != j])
    W = np.array(fit.w_policy, dtype=float)
    W0, Wbig = W.copy(), W.copy()
    W0[j] = 0.0
    Wbig[j] = 1e3
    base = dataclasses.replace(fit, policy_basis=dropped, w_policy=W0)
    big = dataclasses.replace(fit, policy_basis=dropped, w_policy=Wbig)
    a = rollout(log, track, segment, base, horizon_factor=0.2)
    b = rollout(log, track, segment, big, horizon_factor=0.2)
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.base_xyz, b.base_xyz)
    reads = np.array([phi[pi.columns[j]] not in (None, 0.0) for phi in a.features])
    assert reads[0] and (a.off_support[reads]).all()
    assert leaves_support(big, a.features[0])
    # without a stored support nothing is off it
    assert not leaves_support(dataclasses.replace(
        fit, basis=fit.basis.with_support(None), policy_basis=pi), a.features[0])

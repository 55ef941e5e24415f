"""refine with a selection whose policies are in a basis of their own (select's
--policy-basis): the full space fitted alike, the learner's noise scaled by the policy basis,
weights.parquet carrying it."""

from __future__ import annotations

import dataclasses

import numpy as np
import polars as pl

from sas_pipe.artifacts.selection import load_fits, load_summary
from sas_pipe.engine import EngineConfig
from sas_pipe.model.basis import Basis
from sas_pipe.refine import outputs as O
from sas_pipe.refine.full import fit_full
from sas_pipe.refine.stage import exploration_sigma, select_config, training_tables


def test_full_space_and_learner_act_in_the_policy_basis(selected_run, tmp_path):
    summary = load_summary(selected_run)
    scfg = dataclasses.replace(select_config(summary), policy_basis="linear")
    paths = training_tables(selected_run, scfg, summary)
    arm = load_fits(selected_run)[("turn", "Arm")]
    sensors = [c for c in arm.basis.columns if c.startswith("s.")]
    got = fit_full(paths, scfg, {"turn": "arm"}, EngineConfig(progress=False), sensors)["turn"]
    # the value fit is select's; the policy is linear over the same state
    assert got.basis == arm.basis
    np.testing.assert_allclose(got.w_value, arm.w_value, rtol=1e-9, atol=1e-9)
    linear = Basis.linear(arm.basis.columns)
    # over the columns the turn's samples reach (select's --basis-support data), as select's
    assert got.policy_basis.with_support(None) == linear
    assert got.policy_basis == arm.policy_basis
    assert got.w_policy.shape == (linear.n_basis, len(arm.motor_columns))
    # exploration noise: per weight, explore x action RMS / RMS norm of the policy's features
    rows = pl.concat([pl.read_parquet(p) for p in paths]).filter(pl.col("segment") == "turn")
    psi_sq = np.mean(np.sum(got.policy_features(rows) ** 2, axis=1))
    acts = rows.select(got.motor_columns).cast(pl.Float64).to_numpy()
    rms = np.sqrt(np.mean(acts ** 2, axis=0))
    rms = np.where(rms > 0, rms, rms[rms > 0].min())
    np.testing.assert_allclose(exploration_sigma(paths, "turn", got, 0.1),
                               0.1 * rms / np.sqrt(psi_sq), rtol=1e-12)
    # weights.parquet keeps the policy basis
    (tmp_path / O.REFINE_DIR).mkdir()
    O.weights_frame([("full", "fitted", got)]).write_parquet(
        tmp_path / O.REFINE_DIR / O.WEIGHTS_FILE)
    back = O.load_weights(tmp_path)[("turn", "full", "fitted")]
    assert back.policy_basis == got.policy_basis and back.basis == got.basis
    np.testing.assert_array_equal(back.w_policy, got.w_policy)

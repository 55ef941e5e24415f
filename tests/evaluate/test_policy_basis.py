"""A rollout acts in the fit's policy basis (select's --policy-basis), and a stored rollout's
key tells two policy bases apart."""

from __future__ import annotations

import dataclasses

import numpy as np
import polars as pl

from sas_pipe.artifacts.selection import Fit, load_fits, load_selection
from sas_pipe.closedloop.rollout import rollout
from sas_pipe.evaluate.tasks import Task, task_key
from sas_pipe.model.basis import Basis

from .conftest import DEMO, policy_segment


def test_rollout_acts_in_the_policy_basis(run_dir, demo):
    """The policy in its own (linear) basis beside the rbf value fit runs exactly as the same
    weights in a fit whose only basis is that linear one: the value basis plays no part."""
    log, track = demo
    segment = policy_segment(run_dir)
    sel = load_selection(run_dir)
    name = sel.filter((pl.col("segment") == segment) & pl.col("selected"))["abstraction"][0]
    fit = load_fits(run_dir)[(segment, name)]
    linear = Basis.linear(fit.basis.columns)
    rows = pl.read_parquet(run_dir / "features" / f"{DEMO}.parquet").filter(
        pl.col("segment") == segment)
    own = dataclasses.replace(fit, policy_basis=linear,
                              w_policy=np.zeros((linear.n_basis, len(fit.motor_columns))))
    W = np.linalg.lstsq(own.policy_features(rows),
                        rows.select(fit.motor_columns).to_numpy().astype(float), rcond=None)[0]
    own = dataclasses.replace(own, w_policy=W)
    alone = Fit(fit.segment, fit.abstraction, fit.motor, linear, fit.motor_columns,
                np.zeros(linear.n_basis), W)
    a = rollout(log, track, segment, own, horizon_factor=0.3)
    b = rollout(log, track, segment, alone, horizon_factor=0.3)
    assert len(a.actions) > 0 and np.abs(a.actions).max() > 0
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.base_xyz, b.base_xyz)
    np.testing.assert_array_equal(a.wrist_xyz, b.wrist_xyz)


def test_a_stored_rollouts_key_covers_the_policy_basis(tmp_path):
    log = tmp_path / "demo.mcap"
    log.write_bytes(b"not a log: only its digest is read")
    cols = ("s.x.a", "s.x.b")
    ranges = {c: (0.0, 1.0) for c in cols}
    value = Basis.rbf(cols, ranges, n_rbf=8)
    wider = Basis.rbf(cols, ranges, n_rbf=8, width_spacings=2.0)   # as many functions
    fit = Fit("turn", "X", "arm", value, ("a.arm.wrist",), np.zeros(value.n_basis),
              np.ones((value.n_basis, 1)))

    def key(f: Fit) -> str:
        return task_key(Task(str(log), True, "turn", "chosen", 1, f, 1.5, None))

    # the same weights in another basis are another policy
    assert key(fit) != key(dataclasses.replace(fit, policy_basis=wider))
    assert key(fit) == key(dataclasses.replace(fit))

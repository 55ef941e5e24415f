"""The quadratic policy basis (SelectConfig.policy_basis = "quadratic"): its functions against
a direct computation, nulls, round trip, the policy against an independent ridge, and the
stage's value fit untouched by it."""

from __future__ import annotations

import numpy as np

from sas_pipe.model.basis import Basis
from sas_pipe.model.stats import solve

from .test_policy_basis import VALUE_COLUMNS, _demos, _sample_weights, _select, _stats, _sum

RANGES = {"s.p.x": (-2.0, 2.0), "s.p.y": (0.0, 10.0), "m.q.z": (1.0, 3.0)}


def test_functions_are_scaled_products():
    b = Basis.quadratic(list(RANGES), RANGES)
    assert b.n_basis == 3 + 6 + 1
    X = np.array([[1.0, 7.5, 1.5], [-2.0, 0.0, 3.0]])
    z = np.array([[0.5, 0.5, -0.5], [-1.0, -1.0, 1.0]])    # (x - mid) / half-width, by hand
    want = [[*zi, zi[0] ** 2, zi[0] * zi[1], zi[0] * zi[2], zi[1] ** 2, zi[1] * zi[2],
             zi[2] ** 2, 1.0] for zi in z]
    np.testing.assert_allclose(b.dense(X), want, rtol=1e-15, atol=1e-15)


def test_null_contributes_zeros():
    b = Basis.quadratic(list(RANGES), RANGES)
    D = b.dense(np.array([[np.nan, 10.0, 2.0]]))         # y at the top, z at the middle
    np.testing.assert_array_equal(D, [[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0]])


def test_round_trip():
    b = Basis.quadratic(["s.p.x", "m.q.z"], RANGES)
    assert Basis.from_json(b.to_json()) == b
    assert b.to_dict()["ranges"] == [[-2.0, 2.0], [1.0, 3.0]]


def test_policy_is_the_ridge_on_the_quadratic_features(rng, small_rbf):
    quad = Basis.quadratic(small_rbf.columns, dict(zip(small_rbf.columns, small_rbf.ranges)))
    demos = _demos(rng, small_rbf)
    sol = solve(_sum(_stats(small_rbf, demos, "uniform", quad)), 1e-8, policy_ridge=0.01)
    Psi = np.vstack([quad.dense(X) for X, _, _ in demos])
    a = np.vstack([a for _, a, _ in demos])
    sw = np.sqrt(_sample_weights(demos, "uniform"))
    G = Psi.T @ Psi
    lam = 0.01 * np.trace(G) / G.shape[0]
    aug = np.vstack([Psi, np.sqrt(lam) * np.eye(quad.n_basis)])
    rhs = np.vstack([a * sw[:, None], np.zeros((quad.n_basis, a.shape[1]))])
    np.testing.assert_allclose(sol.w_pi, np.linalg.lstsq(aug, rhs, rcond=None)[0], rtol=1e-7,
                               atol=1e-9)


def test_stage_quadratic_policy_leaves_the_value_fit(synthetic_run):
    run, lib, _ = synthetic_run
    sel, fits, _ = _select(run, lib, policy_basis="same")
    sel_q, fits_q, loaded = _select(run, lib, policy_basis="quadratic")
    for c in VALUE_COLUMNS:
        assert sel_q[c].equals(sel[c]), c
    for x, y in zip(fits_q["w_value"].to_list(), fits["w_value"].to_list()):
        assert np.array_equal(np.array(x).view(np.int64), np.array(y).view(np.int64))
    for fit in loaded.values():
        n = len(fit.basis.columns)
        assert fit.policy_basis.kind == "quadratic"
        assert fit.policy_basis.columns == fit.basis.columns
        assert fit.w_policy.shape == (n + n * (n + 1) // 2 + 1, len(fit.motor_columns))


def test_quadratic_policy_basis_needs_declared_ranges(tmp_path):
    from .test_cli import one_line_error, run, select_run

    def edit(k, df, ranges):
        return df, {c: r for c, r in ranges.items() if c != "s.sig.v1"}
    runp, lib = select_run(tmp_path, edit=edit)
    one_line_error(run(runp, "--abstractions", lib, "--basis", "linear", "--policy-basis",
                       "quadratic"), "s.sig.v1", "quadratic basis")
    assert not (runp / "selection").exists()


def test_quadratic_is_a_policy_basis_only(tmp_path):
    import pytest
    from click.testing import CliRunner

    from sas_pipe.cli import main
    from sas_pipe.errors import ConfigError
    from sas_pipe.model.config import SelectConfig

    from .test_cli import one_line_error, select_run

    with pytest.raises(ConfigError, match="basis"):
        SelectConfig(basis="quadratic")
    runp, lib = select_run(tmp_path)
    # through the main group, which makes click's usage errors one line
    res = CliRunner().invoke(main, ["select", str(runp), "--abstractions", str(lib),
                                    "--basis", "quadratic"])
    one_line_error(res, "--basis", "quadratic")
    assert not (runp / "selection").exists()

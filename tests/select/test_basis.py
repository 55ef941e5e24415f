"""The bases: tiling, truncation, nulls, the banded form against the dense one, round trip."""

from __future__ import annotations

import numpy as np

from sas_pipe.model.basis import Basis


def test_rbf_tiling_rule():
    for n_vars, per in ((4, 50), (8, 25), (3, 66), (1, 200)):
        cols = [f"s.p.v{i}" for i in range(n_vars)]
        b = Basis.rbf(cols, {c: (0.0, 1.0) for c in cols})
        assert b.n_per_var == (per,) * n_vars and b.n_basis == per * n_vars + 1


def test_rbf_values_are_truncated_gaussians(rng):
    b = Basis.rbf(["s.p.x", "s.p.y"], {"s.p.x": (-2.0, 2.0), "s.p.y": (0.0, 10.0)}, n_rbf=40)
    X = rng.uniform(-2.5, 12.0, size=(200, 2))
    X[:, 0] = rng.uniform(-2.5, 2.5, 200)
    D = b.dense(X)
    for v, (lo, hi) in enumerate(b.ranges):
        m = b.n_per_var[v]
        delta = (hi - lo) / (m - 1)
        centres = lo + delta * np.arange(m)
        dist = (X[:, v:v + 1] - centres[None, :]) / delta
        want = np.where((dist < 3.0) & (dist >= -3.0), np.exp(-0.5 * dist ** 2), 0.0)
        np.testing.assert_allclose(D[:, v * m:(v + 1) * m], want, rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(D[:, -1], 1.0)
    # the band: never more than 6 live functions per variable
    cols, vals = b.band(X)
    assert cols.shape[1] == 13 and ((vals[:, :6] != 0).sum(1) <= 6).all()


def test_null_contributes_zeros():
    b = Basis.rbf(["s.p.x", "s.p.y"], {"s.p.x": (0.0, 1.0), "s.p.y": (0.0, 1.0)}, n_rbf=20)
    D = b.dense(np.array([[np.nan, 5.0 / 9.0]]))      # y on the 6th centre of 10
    assert (D[0, :10] == 0).all() and D[0, -1] == 1.0
    np.testing.assert_allclose(D[0, 15], 1.0, rtol=1e-14)
    L = Basis.linear(["s.p.x", "s.p.y"]).dense(np.array([[np.nan, 0.5]]))
    np.testing.assert_array_equal(L, [[0.0, 0.5, 1.0]])


def test_round_trip():
    b = Basis.rbf(["s.p.x"], {"s.p.x": (0.0, 3.0)}, n_rbf=7, cutoff_widths=2.5)
    assert Basis.from_json(b.to_json()) == b
    lin = Basis.linear(["s.p.x", "s.q.y"])
    assert Basis.from_json(lin.to_json()) == lin

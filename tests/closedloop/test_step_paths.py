"""A rollout's per-step paths on Python floats against the array expressions they stand for:
the linear basis of one state (`Basis.dense` of a 1-row X, the policy's every control step)
is the same bits as that row of a many-row call."""

from __future__ import annotations

import math

import numpy as np

from sas_pipe.model.basis import FLOAT_MAX, Basis

EDGES = [0.0, -0.0, math.nan, math.inf, -math.inf, FLOAT_MAX, -FLOAT_MAX, 1e-310, -2.5, 3.0]


def test_linear_dense_of_one_state_is_the_array_path():
    rng = np.random.default_rng(3)
    cols = ("a", "b", "c", "d")
    X = np.array([rng.choice(EDGES, len(cols)) for _ in range(200)]
                 + [rng.normal(0.0, 10.0, len(cols)) for _ in range(50)])
    for basis in (Basis.linear(cols), Basis("linear", cols, support=(0, 2, 4))):
        many = basis.dense(X)   # the array operations (more than one row)
        assert many.shape == (len(X), len(cols) + 1)
        for i in range(len(X)):
            one = basis.dense(X[i:i + 1])
            assert one.shape == (1, len(cols) + 1) and one.dtype == np.float64
            assert one.tobytes() == many[i:i + 1].tobytes(), X[i]

"""Factories for select's tests: random Fig. 2 inputs and synthetic runs on disk."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sas_pipe.model.basis import Basis
from sas_pipe.testing.synthetic import SyntheticSpec, write_run


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def random_demo(rng: np.random.Generator, basis: Basis, T: int, m: int = 2):
    """(X, a, r) for one demonstration: X (T, n_vars) with a few nulls, a (T, m), r (T,)."""
    X = rng.uniform(-0.1, 1.1, size=(T, len(basis.columns)))
    X[rng.random(X.shape) < 0.05] = np.nan
    return X, rng.normal(size=(T, m)), rng.normal(size=T) * 3.0


@pytest.fixture
def small_rbf() -> Basis:
    cols = ["s.x.a", "s.x.b", "s.x.c"]
    return Basis.rbf(cols, {c: (0.0, 1.0) for c in cols}, n_rbf=24)


@pytest.fixture
def synthetic_run(tmp_path: Path):
    """A run directory with 6 synthetic demonstrations; returns (run_dir, library, spec)."""
    spec = SyntheticSpec()
    lib = write_run(tmp_path / "run", spec, 6, seed=1)
    return tmp_path / "run", lib, spec

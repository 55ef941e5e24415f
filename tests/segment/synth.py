"""Synthetic feature tables with planted changepoints, and a two-abstraction library.

Abstraction "A" (sensor s.a.x, motor program nav) and "B" (sensor s.b.x, motor program arm).
In a segment that A explains, s.a.x moves steadily (so the return, -1 a step, is a linear
function of it) while s.b.x sits still; in B's segments the roles swap, and the driving
program's command is non-zero while the other's is zero.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import polars as pl

LIBRARY = """
[[abstraction]]
name = "A"
sensors = ["s.a.*"]
motor = "nav"

[[abstraction]]
name = "B"
sensors = ["s.b.*"]
motor = "arm"
"""

# The model the defaults were before issue 34 (CST's return on the RBF basis, the motor levels
# on the same basis, their variance per segment, merging on the motor program, every cut the
# search finds kept, whatever the commands show there): the tests of
# the return's evidence and of the extensions built on it ask for it by name.
RBF_RETURN = {"motor_basis": "rbf", "return_weight": 1.0, "motor_constant_precision": 1e-8,
              "motor_variance": "segment", "merge_on": "motor", "smooth_f": 0.0}

RANGES = {"s.a.x": [0.0, 1.0], "s.b.x": [0.0, 1.0], "m.nav.speed": [-1.0, 1.0],
          "m.arm.q0": [-1.0, 1.0], "a.nav.speed": [-2.0, 2.0], "a.arm.q0": [-2.0, 2.0]}


def write_library(directory: Path) -> Path:
    path = directory / "library.toml"
    path.write_text(LIBRARY)
    return path


def planted_table(lengths: list[int], owners: str, seed: int = 0, demo_id: str = "demo-000000",
                  noise: float = 1e-3) -> pl.DataFrame:
    """Segments of the given lengths, segment i explained by owners[i] ("A" or "B")."""
    rng = np.random.default_rng(seed)
    a, b = [0.2], [0.2]
    speed, q0, labels = [], [], []
    for i, (n, who) in enumerate(zip(lengths, owners)):
        for _ in range(n):
            if who == "A":
                a.append(a[-1] + 0.3 / max(lengths))
                b.append(b[-1])
                speed.append(0.5)
                q0.append(0.0)
            else:
                a.append(a[-1])
                b.append(b[-1] + 0.3 / max(lengths))
                speed.append(0.0)
                q0.append(0.5)
            labels.append(i)
    T = sum(lengths)
    x_a = np.array(a[1:]) + noise * rng.standard_normal(T)
    x_b = np.array(b[1:]) + noise * rng.standard_normal(T)
    m_speed = np.array(speed) + noise * rng.standard_normal(T)
    m_q0 = np.array(q0) + noise * rng.standard_normal(T)
    return pl.DataFrame({
        "demo_id": [demo_id] * T, "step": np.arange(T, dtype=np.int64),
        "t": np.arange(T) * 0.05, "segment": [f"seg{i}" for i in labels],
        "segment_index": np.array(labels, dtype=np.int32),
        "s.a.x": x_a, "s.b.x": x_b,
        "m.nav.speed": m_speed, "m.arm.q0": m_q0,
        # a: this step's change of the level in force (the next step's m), as featurize writes
        "a.nav.speed": np.append(np.diff(m_speed), 0.0),
        "a.arm.q0": np.append(np.diff(m_q0), 0.0),
    })


def write_table(df: pl.DataFrame, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    df.write_parquet(path, metadata={"sas_pipe.ranges": json.dumps(RANGES)})
    return path

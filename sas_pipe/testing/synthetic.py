"""Synthetic feature tables that follow DESIGN.md's feature-table contract.

For select's tests and benchmarks, without the simulator: each demonstration has segments of
random length; in every segment one group of sensor columns ("signal") tracks the progress
through the segment (so it predicts the return to the segment's end), the others are random
walks unrelated to it ("noise"). One motor program's commands vary, another's hold at zero
up to noise (inactive); as featurize writes them, m.<program>.* is the command level in force
(the previous step's command, 0 at the start) and a.<program>.* its change this step. Which group is the signal is a parameter, so tests can check that the fit
finds it without the code knowing.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.constants import RANGES_METADATA_KEY


@dataclass(frozen=True)
class SyntheticSpec:
    """groups: sensor program name -> number of variables (columns s.<group>.v<i>, range
    [0, 1]); signal: the group that tracks progress; segments: names; length range per
    segment; motors: active program (2 variables) and inactive program (2 variables)."""

    groups: tuple[tuple[str, int], ...] = (("sig", 2), ("noise_a", 2), ("noise_b", 4))
    signal: str = "sig"
    segments: tuple[str, ...] = ("one", "two")
    min_len: int = 20
    max_len: int = 40
    active_motor: str = "drive"
    inactive_motor: str = "hold"
    noise_sd: float = 0.01

    def library_toml(self, motor: str | None = None) -> str:
        """A library with one abstraction per group (all on the active motor), plus the first
        group on the inactive motor."""
        motor = motor or self.active_motor
        parts = []
        for g, _ in self.groups:
            parts.append(f'[[abstraction]]\nname = "{g}"\nsensors = ["s.{g}.*"]\n'
                         f'motor = "{motor}"\n')
        g0 = self.groups[0][0]
        parts.append(f'[[abstraction]]\nname = "{g0}@{self.inactive_motor}"\n'
                     f'sensors = ["s.{g0}.*"]\nmotor = "{self.inactive_motor}"\n')
        return "\n".join(parts)

    def columns(self) -> list[str]:
        cols = [f"s.{g}.v{i}" for g, n in self.groups for i in range(n)]
        for prefix in ("m", "a"):
            cols += [f"{prefix}.{self.active_motor}.{v}" for v in ("speed", "turn")]
            cols += [f"{prefix}.{self.inactive_motor}.{v}" for v in ("a", "b")]
        return cols

    def ranges(self) -> dict[str, list[float]]:
        r = {f"s.{g}.v{i}": [0.0, 1.0] for g, n in self.groups for i in range(n)}
        levels = {f"{self.active_motor}.speed": 0.5, f"{self.active_motor}.turn": 1.0,
                  f"{self.inactive_motor}.a": 1.0, f"{self.inactive_motor}.b": 1.0}
        r.update({f"m.{c}": [-lim, lim] for c, lim in levels.items()})
        r.update({f"a.{c}": [-2 * lim, 2 * lim] for c, lim in levels.items()})
        return r


def synthetic_demo(spec: SyntheticSpec, demo_id: str, seed: int,
                   lengths: dict[str, int] | None = None) -> pl.DataFrame:
    """One demonstration's feature table (float64; a few nulls in a noise group)."""
    rng = np.random.default_rng(seed)
    data: dict[str, list] = {c: [] for c in ["demo_id", "step", "t", "segment",
                                             "segment_index"] + spec.columns()}
    commands: dict[str, list] = {c[2:]: [] for c in spec.columns() if c.startswith("m.")}
    step = 0
    for si, seg in enumerate(spec.segments):
        T = (lengths or {}).get(seg, int(rng.integers(spec.min_len, spec.max_len + 1)))
        if T == 0:
            continue
        frac = (np.arange(T) + 0.5) / T          # progress through the segment
        to_go = (T - np.arange(T)) / spec.max_len  # steps left, what the return counts
        for g, n in spec.groups:
            for i in range(n):
                if g == spec.signal:
                    # each variable a different smooth function of the steps left
                    x = 0.05 + 0.9 * (to_go if i % 2 == 0 else to_go ** 2)
                    x = x + rng.normal(0, spec.noise_sd, T)
                    vals = list(x)
                else:
                    x = np.clip(rng.uniform(0.2, 0.8) + np.cumsum(rng.normal(0, 0.03, T)),
                                0, 1)
                    vals = list(x)
                    if i == 0:
                        for j in rng.choice(T, size=max(1, T // 10), replace=False):
                            vals[j] = None   # no reading: a null
                data[f"s.{g}.v{i}"].extend(vals)
        commands[f"{spec.active_motor}.speed"].extend(0.3 * (1 - frac) + rng.normal(0, .02, T))
        commands[f"{spec.active_motor}.turn"].extend(np.sin(6 * frac) * .2
                                                     + rng.normal(0, .02, T))
        commands[f"{spec.inactive_motor}.a"].extend([0.0] * T)
        commands[f"{spec.inactive_motor}.b"].extend(rng.normal(0, 0.002, T))  # holding noise
        data["demo_id"].extend([demo_id] * T)
        data["step"].extend(range(step, step + T))
        data["t"].extend((np.arange(step, step + T) / 20.0).tolist())
        data["segment"].extend([seg] * T)
        data["segment_index"].extend([si] * T)
        step += T
    for c, u in commands.items():   # level in force = the previous command; a = the change
        u = np.asarray(u, float)
        m = np.concatenate([[0.0], u[:-1]])
        data[f"m.{c}"], data[f"a.{c}"] = list(m), list(u - m)
    schema = {"demo_id": pl.String, "step": pl.Int64, "t": pl.Float64, "segment": pl.String,
              "segment_index": pl.Int32}
    schema.update({c: pl.Float64 for c in spec.columns()})
    return pl.DataFrame(data, schema=schema)


def write_demo(df: pl.DataFrame, path: Path, ranges: dict[str, list[float]]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    df.write_parquet(path, metadata={RANGES_METADATA_KEY: json.dumps(ranges)})
    return path


def write_run(run_dir: Path, spec: SyntheticSpec, n_demos: int, seed: int = 0) -> Path:
    """RUN/features/demo_XXXX.parquet for n_demos demonstrations, and RUN/library.toml;
    returns the library path."""
    run_dir = Path(run_dir)
    for k in range(n_demos):
        did = f"demo_{k:04d}"
        write_demo(synthetic_demo(spec, did, seed * 100003 + k),
                   run_dir / "features" / f"{did}.parquet", spec.ranges())
    lib = run_dir / "library.toml"
    lib.write_text(spec.library_toml())
    return lib


# --- A run whose only informative-looking extra variable names the demonstration.
#
# Each demonstration's segments have random lengths; `s.prog.v0` is the progress fraction
# through the segment (which does not tell how many steps are left: that depends on the length),
# `s.pad.v0` is one random number per demonstration, constant over all its steps (it says
# nothing about progress, but lets an in-sample fit tell the demonstrations apart and so
# memorise each one's length), `s.walk.v0` a random walk. The library pairs each of the first
# and the last with and without the pad.
PADDED_SEGMENTS = ("one", "two")
PADDED_RANGES = {"s.prog.v0": [0.0, 1.0], "s.pad.v0": [0.0, 1.0], "s.walk.v0": [0.0, 1.0],
          "m.drive.speed": [-0.5, 0.5], "m.drive.turn": [-1.0, 1.0],
          "a.drive.speed": [-1.0, 1.0], "a.drive.turn": [-2.0, 2.0]}
PADDED_LIBRARY = "\n".join(
    f'[[abstraction]]\nname = "{name}"\nsensors = {sensors}\nmotor = "drive"\n'
    for name, sensors in (("Prog", '["s.prog.*"]'), ("ProgPad", '["s.prog.*", "s.pad.*"]'),
                          ("Walk", '["s.walk.*"]'), ("WalkPad", '["s.walk.*", "s.pad.*"]')))
PADDED = ("ProgPad", "WalkPad")   # the spaces that hold the pad


def padded_demo(demo_id: str, rng: np.random.Generator) -> pl.DataFrame:
    pad = float(rng.uniform(0.05, 0.95))
    parts = []
    step = 0
    for si, seg in enumerate(PADDED_SEGMENTS):
        T = int(rng.integers(15, 60))
        frac = (np.arange(T) + 0.5) / T
        walk = np.clip(rng.uniform(0.3, 0.7) + np.cumsum(rng.normal(0, 0.03, T)), 0, 1)
        parts.append(pl.DataFrame({
            "demo_id": [demo_id] * T, "step": np.arange(step, step + T),
            "t": np.arange(step, step + T) / 10.0, "segment": [seg] * T,
            "segment_index": np.full(T, si, dtype=np.int32),
            "s.prog.v0": frac + rng.normal(0, 0.01, T), "s.pad.v0": np.full(T, pad),
            "s.walk.v0": walk,
            "m.drive.speed": 0.3 * (1 - frac) + rng.normal(0, 0.02, T),
            "m.drive.turn": 0.2 * np.sin(6 * frac) + rng.normal(0, 0.02, T)}))
        step += T
    demo = pl.concat(parts)
    # a: each step's change of the level in force (the next step's m), as featurize writes it
    return demo.with_columns(
        (pl.col(m).shift(-1).fill_null(pl.col(m)) - pl.col(m)).alias("a." + m[2:])
        for m in ("m.drive.speed", "m.drive.turn"))


def write_padded_run(run_dir: Path, n_demos: int, seed: int) -> Path:
    """RUN/features/*.parquet and RUN/library.toml; returns the library path."""
    rng = np.random.default_rng(seed)
    for k in range(n_demos):
        did = f"demo_{k:04d}"
        write_demo(padded_demo(did, rng), run_dir / "features" / f"{did}.parquet", PADDED_RANGES)
    lib = run_dir / "library.toml"
    lib.write_text(PADDED_LIBRARY)
    return lib

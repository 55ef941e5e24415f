"""Reading one demonstration's feature table for segment: its model features and targets.

segment needs less of a table than select: `demo_id`, `step`, the sensor (and motor) columns
the library names, their declared ranges, and a reward column only with reward="column". It
never reads `segment` or `segment_index` (finding them is its job), so a table without them
is fine. Each model's basis is select's (sas_pipe.model.basis), over the columns the library's
globs bind (sas_pipe.programs.library).
"""

from __future__ import annotations

import fnmatch
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.artifacts.features import (
    TableSpec,
    check_finite,
    check_numeric,
    read_spec,
    to_array,
    without_columns,
)
from sas_pipe.constants import MOTOR_PREFIX, RANGES_METADATA_KEY, REWARD_COLUMN
from sas_pipe.errors import InputFileError
from sas_pipe.model.basis import Basis
from sas_pipe.programs.library import load_library
from sas_pipe.segment.config import SegmentConfig

REQUIRED_COLUMNS = ("demo_id", "step")


@dataclass(frozen=True)
class ModelPlan:
    """One candidate model q: an abstraction's basis and the motor columns of its program."""

    name: str
    motor: str
    basis: Basis
    motor_columns: tuple[str, ...]


@dataclass(frozen=True)
class SegmentPlan:
    """Every model, bound to the run's reference table, plus the motor columns and ranges."""

    ref_path: Path
    ref_spec: TableSpec
    models: tuple[ModelPlan, ...]
    motor_columns: tuple[str, ...]          # m.<program>.* of every program, table order
    motor_ranges: tuple[tuple[float, float], ...]
    left_out_columns: tuple[str, ...] = ()   # not compared between tables (build_plan)

    @property
    def sensor_columns(self) -> list[str]:
        return list(dict.fromkeys(c for m in self.models for c in m.basis.columns))

    @property
    def n_max(self) -> int:
        return max(m.basis.n_basis for m in self.models)


def read_table_spec(path: Path) -> TableSpec:
    """Columns, dtypes and declared ranges, without the rows; needs only demo_id and step
    (select's reader, with segment's own key columns: the labels are never read here)."""
    return read_spec(path, required=REQUIRED_COLUMNS)


def build_plan(ref: Path, cfg: SegmentConfig, exclude: Sequence[str] = (),
               left_out_columns: Sequence[str] = ()) -> SegmentPlan:
    """Every model of the library (less `exclude`: abstractions whose programs featurize left
    out of some tables) bound to the reference table (less those programs' columns)."""
    spec = without_columns(read_table_spec(ref), left_out_columns)
    library = load_library(cfg.abstractions).without(exclude)
    ranges = spec.range_map
    models = []
    for r in library.resolve(spec.names):
        cols = r.sensor_columns  # the return is regressed on the sensor features (CST)
        check_numeric(ref, spec, list(cols) + list(r.level_columns))
        missing = [c for c in cols if c not in ranges]
        if missing:
            raise InputFileError(ref, f"column {missing[0]!r} (abstraction {r.name!r}) has no "
                                 f"declared range in the {RANGES_METADATA_KEY!r} metadata")
        bad = [c for c in cols if not ranges[c][1] > ranges[c][0]]
        if bad:
            raise InputFileError(ref, f"declared range of {bad[0]!r} is {ranges[bad[0]]}: "
                                 "needs lo < hi")
        basis = Basis.rbf(cols, ranges, cfg.n_rbf, cfg.width_spacings, cfg.cutoff_widths)
        # The motor evidence uses the command levels m.<program>.*: with increments a.* as the
        # actions (DESIGN.md), a steady drive has a = 0, so only m says a program is driving.
        mcols = tuple(c for c in spec.names
                      if fnmatch.fnmatchcase(c, f"{MOTOR_PREFIX}{r.motor}.*"))
        models.append(ModelPlan(r.name, r.motor, basis, mcols))
    motor_columns = tuple(dict.fromkeys(c for m in models for c in m.motor_columns))
    motor_ranges = tuple(ranges.get(c, (-1.0, 1.0)) for c in motor_columns)
    return SegmentPlan(ref, spec, tuple(models), motor_columns, motor_ranges,
                       tuple(left_out_columns))


@dataclass
class DemoData:
    """One demonstration ready for the changepoint search (arrays in step order)."""

    demo_id: str
    steps: np.ndarray            # (T,) int64
    reward: np.ndarray           # (T,) float64
    features: np.ndarray         # (Q, T, N) each model's basis, zero-padded to N
    precisions: np.ndarray       # (Q, N) prior precisions (padding gets 1: it never matters)
    motor: np.ndarray            # (T, C) motor levels scaled by their declared ranges
    own: np.ndarray              # (Q, C) bool: column c is (a copy of) one of q's program's
    program: np.ndarray | None = None   # (Q,) int: q's motor program, numbered in library order
    levels: np.ndarray | None = None    # (T, C) motor levels scaled by max(|lo|, |hi|) (select's
    #                                     activity scale; the driving-program penalty's input)
    program_columns: tuple[np.ndarray, ...] | None = None   # each program's columns of motor
    motor_features: np.ndarray | None = None     # (Q, T, M) the motor columns' own basis
    #                                     (motor_basis "linear"), zero-padded to M; None: the
    #                                     return's basis (`features`)
    motor_precisions: np.ndarray | None = None   # (Q, M) its prior precisions

    @property
    def motor_design(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self.motor_features is None:
            return None
        assert self.motor_precisions is not None
        return self.motor_features, self.motor_precisions

    def driver_groups(self, unit: str) -> list[np.ndarray]:
        """The groups whose activity makes a segment's driving set: each motor program's
        command levels ("program") or each level on its own ("column")."""
        if unit == "column":
            return [np.array([c]) for c in range(self.motor.shape[1])]
        if unit == "program":
            assert self.program_columns is not None
            return list(self.program_columns)
        raise ValueError(f"driver unit must be program or column, not {unit!r}")

    @property
    def T(self) -> int:
        return len(self.steps)

    def merge_program(self, names: Sequence[str]) -> list[str]:
        """Each program's name for the merge (`names`: the programs in library order, as
        `program` numbers them): that of the first program whose command levels every level
        of this one copies all along in this demonstration (the grasped arm's joints are the
        arm's), its own otherwise. Two programs that issue the same commands are one."""
        assert self.program_columns is not None
        cols = self.program_columns
        out = []
        for p, mine in enumerate(cols):
            same = next((o for o in range(p) if len(mine) and all(
                any(np.array_equal(self.motor[:, c], self.motor[:, i]) for i in cols[o])
                for c in mine)), p)
            out.append(names[same])
        return out


def load_demo(path: Path, plan: SegmentPlan, cfg: SegmentConfig) -> DemoData:
    spec = without_columns(read_table_spec(path), plan.left_out_columns)
    diff = _difference(plan.ref_spec, spec)
    if diff:
        raise InputFileError(path, f"schema disagrees with {plan.ref_path.name} ({diff}); "
                             "every feature table of a run must have the same columns")
    sensors, motors = plan.sensor_columns, list(plan.motor_columns)
    extra = []
    if cfg.reward == "column":
        if REWARD_COLUMN not in spec.names:
            raise InputFileError(path, f"reward='column' but the table has no {REWARD_COLUMN!r} "
                                 "column (use reward='task' for -1 a step and a goal reward)")
        extra = [REWARD_COLUMN]
    try:
        df = pl.read_parquet(path, columns=list(dict.fromkeys(
            list(REQUIRED_COLUMNS) + sensors + motors + extra)))
    except (OSError, ValueError, pl.exceptions.PolarsError) as exc:
        raise InputFileError(path, f"cannot read the table ({exc})") from None
    df = df.sort("step")
    check_finite(path, df, sensors + motors + extra, nullable=set(sensors))
    ids = df["demo_id"].unique().to_list()
    if len(ids) > 1:
        raise InputFileError(path, f"holds several demo_id values ({ids[:3]}); one "
                             "demonstration per table")
    steps = df["step"].to_numpy().astype(np.int64)
    if len(steps) and np.any(np.diff(steps) != 1):
        raise InputFileError(path, "column 'step' is not consecutive (a step is missing or "
                             "repeated)")
    if len(steps) < cfg.min_segment_steps:
        raise InputFileError(path, f"demonstration has {len(steps)} steps, fewer than the "
                             f"minimum segment of {cfg.min_segment_steps} (min_segment_steps)")
    T = len(steps)
    if cfg.reward == "column":
        reward = df[REWARD_COLUMN].cast(pl.Float64).to_numpy().astype(np.float64)
    else:
        reward = task_reward(T, cfg.goal_reward)
    Q, N = len(plan.models), plan.n_max
    feats = np.zeros((Q, T, N))
    lam = np.ones((Q, N))
    prior = cfg.return_prior
    for q, m in enumerate(plan.models):
        X = to_array(df, list(m.basis.columns))
        feats[q, :, :m.basis.n_basis] = m.basis.dense(X)
        lam[q, :m.basis.n_basis] = prior.precisions(m.basis.n_basis)
    motor_feats = motor_lam = None
    if cfg.motor_basis == "linear":
        motor_feats, motor_lam = linear_design(df, plan, cfg.motor_prior)
    raw = to_array(df, motors)
    if cfg.first_level == "next" and T > 1:
        # the first step's levels were set before the demonstration's first command: no law
        # of it explains them (docs/segment.md, "The first step")
        raw = np.concatenate([raw[1:2], raw[1:]])
    lo = np.array([a for a, _ in plan.motor_ranges])
    hi = np.array([b for _, b in plan.motor_ranges])
    motor = raw / np.where(hi > lo, hi - lo, 1.0)
    own = np.zeros((Q, len(motors)), dtype=bool)
    for q, m in enumerate(plan.models):
        mine = [motors.index(c) for c in m.motor_columns]
        own[q, mine] = True
        # Another program's column that carries the same command all along (grasped_arm's
        # joints are the arm's) is driven when q's is, not idle.
        for c in range(len(motors)):
            if not own[q, c] and any(np.array_equal(raw[:, c], raw[:, i]) for i in mine):
                own[q, c] = True
    names = list(dict.fromkeys(m.motor for m in plan.models))
    program = np.array([names.index(m.motor) for m in plan.models], dtype=np.int64)
    mag = np.maximum(np.abs(lo), np.abs(hi))
    levels = raw / np.where(mag > 0, mag, 1.0)
    cols_of = {m.motor: m.motor_columns for m in plan.models}
    program_columns = tuple(np.array([motors.index(c) for c in cols_of[p]], dtype=np.int64)
                            for p in names)
    return DemoData(str(ids[0]) if ids else path.stem, steps, reward, feats, lam, motor, own,
                    program, levels, program_columns, motor_feats, motor_lam)


def linear_design(df: pl.DataFrame, plan: SegmentPlan,
                  prior) -> tuple[np.ndarray, np.ndarray]:
    """Each model's state columns scaled to [-0.5, 0.5] by their declared ranges (a null
    reading as 0, the range's middle) and a constant: (Q, T, M) zero-padded to the widest
    model, and the prior precisions (Q, M) (the motor prior's: weights weight_precision, the
    constant motor_constant_precision; padding 1, which never matters)."""
    ranges = plan.ref_spec.range_map
    M = 1 + max(len(m.basis.columns) for m in plan.models)
    out = np.zeros((len(plan.models), df.height, M))
    lam = np.ones((len(plan.models), M))
    for q, m in enumerate(plan.models):
        cols = list(m.basis.columns)
        X = to_array(df, cols)
        lo = np.array([ranges[c][0] for c in cols])
        hi = np.array([ranges[c][1] for c in cols])
        Z = np.nan_to_num((X - lo) / (hi - lo) - 0.5, nan=0.0)
        out[q, :, :len(cols)] = Z
        out[q, :, len(cols)] = 1.0
        lam[q, :len(cols) + 1] = prior.precisions(len(cols) + 1)
    return out, lam


def task_reward(T: int, goal_reward: float) -> np.ndarray:
    """-1 a step, plus `goal_reward` on the last step (the task's goal)."""
    r = -np.ones(T)
    if T:
        r[-1] += goal_reward
    return r


def returns(reward: np.ndarray) -> np.ndarray:
    """R_t = r_t + r_{t+1} + ... + r_{T-1} (undiscounted return to the end)."""
    return np.cumsum(reward[::-1])[::-1].copy()


def _difference(ref: TableSpec, other: TableSpec) -> str:
    """Like TableSpec.difference, but the segment labels may be present in one and not the
    other (segment never reads them)."""
    drop = {"segment", "segment_index"}

    def strip(s: TableSpec) -> TableSpec:
        return TableSpec(tuple(c for c in s.columns if c[0] not in drop), s.ranges)

    return strip(ref).difference(strip(other))

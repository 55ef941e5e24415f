"""The map step: one demonstration's Fig. 2 statistics for every (segment, abstraction).

`demo_task` is the engine's task function (top level, picklable item and result). It reads one
feature table, checks it against the run's reference table, and returns small results: per
(segment, abstraction) a `Stats`, per (segment, m column) the moments that decide whether
the motor program is active, and each segment's length.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.artifacts.feature_table import with_phase_skills
from sas_pipe.artifacts.features import (
    TableSpec,
    check_finite,
    read_rows,
    read_spec,
    to_array,
    without_columns,
)
from sas_pipe.artifacts.segments import apply as apply_segments
from sas_pipe.constants import REWARD_COLUMN, SENSOR_PREFIX
from sas_pipe.errors import InputFileError
from sas_pipe.model.basis import Basis
from sas_pipe.model.packed import Packed, add_packed
from sas_pipe.model.phases import PhaseLevel, join_short_phases
from sas_pipe.model.stats import (
    PolicyBand,
    Stats,
    batch_stats,
    batch_stats_live,
    segment_rewards,
)
from sas_pipe.programs.motors.base import HOLD_START


@dataclass(frozen=True)
class AbstractionPlan:
    """One candidate space bound to the run's columns, with its basis.

    basis.columns: the state (sensor columns, plus the m columns with increment actions);
    motor_columns: the actions the policy is fitted to (a.<motor>.*, or m.<motor>.* with
    absolute actions); level_columns: m.<motor>.*, which decide whether the program is active.
    policy_basis: the policy's own basis (SelectConfig.policy_basis), over the same state
    columns; None: the policy is fitted in `basis`, like the value.
    """

    name: str
    motor: str
    basis: Basis
    motor_columns: tuple[str, ...]
    level_columns: tuple[str, ...] = ()
    policy_basis: Basis | None = None

    def zero_stats(self) -> Stats:
        """Statistics of no samples, shaped for this space's value and policy bases."""
        return Stats.zeros(self.basis.n_basis, len(self.motor_columns),
                           None if self.policy_basis is None else self.policy_basis.n_basis)


@dataclass(frozen=True)
class RunPlan:
    """What every map task needs: the reference table, the abstractions, the fit settings."""

    ref_path: Path
    ref_spec: TableSpec
    abstractions: tuple[AbstractionPlan, ...]
    rho: float
    reward: str            # "segments" or "column"
    accumulation: str      # "live", "banded" or "dense" (model.stats.batch_stats)
    segments_file: Path | None = None  # --segments auto: segment's segments.parquet
    policy_weighting: str = "rho"      # "rho" (the value fit's) or "uniform" (stats.py)
    # --segments phases: the tables' phase labels, joined into the level's skills
    phases: PhaseLevel | None = None
    # columns of programs featurize left out of some tables: not compared between tables
    left_out_columns: tuple[str, ...] = ()
    # per motor program, the command channels it does not drive that another program's level
    # column shows, with how the robot holds them meanwhile (`undriven_channels`)
    undriven: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = ()

    def undriven_of(self, motor: str) -> tuple[tuple[str, str], ...]:
        return dict(self.undriven).get(motor, ())

    @property
    def state_columns(self) -> list[str]:
        bases = [b for a in self.abstractions for b in (a.basis, a.policy_basis) if b is not None]
        return list(dict.fromkeys(c for b in bases for c in b.columns))

    @property
    def motor_columns(self) -> list[str]:
        """Every action column of some abstraction."""
        return list(dict.fromkeys(c for a in self.abstractions for c in a.motor_columns))

    @property
    def level_columns(self) -> list[str]:
        """Every m column of some abstraction (their moments decide eligibility)."""
        return list(dict.fromkeys(c for a in self.abstractions for c in a.level_columns))

    @property
    def columns(self) -> list[str]:
        return list(dict.fromkeys(self.state_columns + self.motor_columns + self.level_columns))


@dataclass(frozen=True)
class DemoItem:
    path: Path
    plan: RunPlan
    # the statistics packed to the functions their samples reach (model/packed.py: the map's
    # chunks sum them so); False: full arrays
    packed: bool = False


@dataclass
class Moments:
    """Count, mean and sum of squared deviations of one motor column (Chan et al. combine)."""

    n: int = 0
    mean: float = 0.0
    m2: float = 0.0

    @classmethod
    def of(cls, x: np.ndarray) -> Moments:
        if len(x) == 0:
            return cls()
        mu = float(x.mean())
        return cls(len(x), mu, float(((x - mu) ** 2).sum()))

    def add(self, o: Moments) -> Moments:
        if o.n == 0:
            return self
        if self.n == 0:
            self.n, self.mean, self.m2 = o.n, o.mean, o.m2
            return self
        n = self.n + o.n
        delta = o.mean - self.mean
        self.mean += delta * o.n / n
        self.m2 += o.m2 + delta * delta * self.n * o.n / n
        self.n = n
        return self

    @property
    def std(self) -> float:
        return float(np.sqrt(self.m2 / self.n)) if self.n else 0.0

    @property
    def rms(self) -> float:
        """Root mean square about zero: sqrt(mean^2 + variance)."""
        return float(np.sqrt(self.mean ** 2 + self.m2 / self.n)) if self.n else 0.0


def motor_activity(moments: dict[tuple[str, str], Moments], segment: str,
                   level_columns: tuple[str, ...],
                   ranges: dict[str, tuple[float, float]]) -> float:
    """How much a motor program drives in `segment`: the largest, over its command levels m,
    of their root mean square over the segment's samples (about zero, so a steady non-zero
    drive counts as much as a varying one) divided by the largest magnitude the level's
    declared range allows, max(|lo|, |hi|) (1 without a declared range: the column's units).

    A holding controller (the arm PID keeping a pose, the base stopped) leaves its levels at
    noise around zero; docs/select.md has the measured gap the threshold sits in."""
    best = 0.0
    for c in level_columns:
        m = moments.get((segment, c))
        if m is None or m.n == 0:
            continue
        lo, hi = ranges.get(c, (-1.0, 1.0))
        scale = max(abs(lo), abs(hi))
        best = max(best, m.rms / scale if scale > 0 else m.rms)
    return best


def held_but_moved(moments: dict[tuple[str, str], Moments], segment: str,
                   undriven: Sequence[tuple[str, str]],
                   ranges: dict[str, tuple[float, float]], frac: float) -> list[str]:
    """The level columns, among a program's `undriven` channels ((column, hold) pairs), that
    the demonstrations move in `segment` though the robot would hold them while the program
    runs: a velocity (HOLD_ZERO) active by motor_activity's measure (its RMS about zero over
    the largest magnitude its range allows) above `frac`, or a set-point (HOLD_START) whose
    standard deviation over the segment's samples exceeds `frac` of its range. A policy over
    that program cannot reproduce such a segment (the gripper closing in a grasp, for a
    program that holds the grasp), so select makes it ineligible there."""
    out = []
    for col, hold in undriven:
        m = moments.get((segment, col))
        if m is None or m.n == 0:
            continue
        lo, hi = ranges.get(col, (-1.0, 1.0))
        if hold == HOLD_START:
            width = hi - lo
            moved = math.sqrt(max(m.m2, 0.0) / m.n) / width if width > 0 else 0.0
        else:
            scale = max(abs(lo), abs(hi))
            moved = m.rms / scale if scale > 0 else m.rms
        if moved > frac:
            out.append(col)
    return out


@dataclass
class DemoResult:
    demo_id: str
    path: Path
    lengths: dict[str, int] = field(default_factory=dict)          # segment -> samples
    segment_index: dict[str, int] = field(default_factory=dict)    # segment -> index
    visits: dict[str, int] = field(default_factory=dict)           # segment -> its visits
    stats: dict[tuple[str, str], Stats | Packed] = field(default_factory=dict)
    moments: dict[tuple[str, str], Moments] = field(default_factory=dict)


def load_demo(path: Path, plan: RunPlan) -> tuple[str, pl.DataFrame]:
    """Read and check one table against the plan's reference table."""
    spec = without_columns(read_spec(path), plan.left_out_columns)
    diff = plan.ref_spec.difference(spec)
    if diff:
        raise InputFileError(path, f"schema disagrees with {plan.ref_path.name} ({diff}); "
                             "every feature table of a run must have the same columns and "
                             "declared ranges")
    columns = plan.columns
    extra = [REWARD_COLUMN] if plan.reward == "column" else []
    if plan.phases is not None:
        df = _phase_rows(path, columns + extra, plan.phases)
    else:
        df = read_rows(path, columns + extra)
    if plan.segments_file is not None:  # --segments auto: the detected segments, not the labels
        df = apply_segments(df, pl.read_parquet(plan.segments_file)).sort("step")
    # only a sensor may lack a reading; a motor program always has a level and a change
    check_finite(path, df, columns + extra,
                 nullable={c for c in columns if c.startswith(SENSOR_PREFIX)})
    ids = df["demo_id"].unique().to_list()
    if len(ids) > 1:
        raise InputFileError(path, f"holds several demo_id values ({ids[:3]}); one "
                             "demonstration per table")
    return (ids[0] if ids else path.stem), df


def _phase_labels(path: Path, columns: list[str]) -> pl.DataFrame:
    """The table's rows with its phase labels; one line naming the table when it has none
    (featurized before the labels, or logs without them)."""
    if not {"phase", "phase_index"} <= set(read_spec(path).names):
        raise InputFileError(path, "has no phase labels (featurized from logs recorded before "
                             "them, or another robot's); use --segments recorded or auto")
    df = read_rows(path, columns + ["phase", "phase_index"])
    if df["phase"].null_count():
        # a log without the segment topic has neither labels: only the found segments remain
        other = ("auto (after `sas-pipe segment`)" if df["segment"].null_count()
                 else "recorded or auto")
        raise InputFileError(path, f"{df['phase'].null_count()} row(s) carry no phase label; "
                             f"use --segments {other}")
    return df


def phase_level(paths: Sequence[Path]) -> PhaseLevel:
    """The phase level of these tables (`model/phases.py`: the demonstrator's phases, one
    that ran fewer than MIN_PHASE_STEPS steps in most of them joined to its neighbour in its
    segment); InputFileError naming a table whose labels disagree with the others' (one name,
    two indices). A table without phase labels adds nothing here: the map refuses it in its own
    line (`_phase_rows`), and it is left out as any unusable table is; with none labelled the
    level is empty and every table is refused so."""
    index: dict[str, int] = {}
    steps: list[dict[str, int]] = []
    for path in paths:
        try:
            df = _phase_labels(path, [])
        except InputFileError:
            continue
        counts = df.group_by("phase", "phase_index").len()
        mine: dict[str, int] = {}
        for phase, i, n in counts.iter_rows():
            if index.setdefault(phase, int(i)) != int(i) or phase in mine:
                raise InputFileError(path, f"phase {phase!r} has phase_index {int(i)} here "
                                     f"but {index[phase]} in another table")
            mine[phase] = int(n)
        steps.append(mine)
    if not steps:
        return PhaseLevel(())
    try:
        return join_short_phases(index, steps)
    except ValueError as exc:
        raise InputFileError(paths[0] if paths else Path("."), f"its phase labels make no "
                             f"phase level: {exc}") from None


def _phase_rows(path: Path, columns: list[str], level: PhaseLevel) -> pl.DataFrame:
    """The table's rows with the phase level's skills as the segments (--segments phases):
    each phase's rows labelled by the skill it is part of, indexed by its first phase."""
    return with_phase_skills(_phase_labels(path, columns), level, path).drop("phase",
                                                                             "phase_index")


def visits(labels: np.ndarray, segment: str) -> list[np.ndarray]:
    """The row indices of each visit of `segment`: each maximal run of consecutive rows (in
    step order) with that label. A phase the demonstrator re-enters has several; a recorded
    segment one."""
    idx = np.flatnonzero(labels == segment)
    if len(idx) == 0:
        return []
    cuts = np.flatnonzero(np.diff(idx) > 1) + 1
    return np.split(idx, cuts)


def segments_of(df: pl.DataFrame) -> list[tuple[str, int]]:
    """(segment, segment_index) in order of first appearance by step."""
    seen = df.select("segment", "segment_index").unique(maintain_order=True)
    return [(s, int(i)) for s, i in seen.iter_rows()]


class DemoArrays:
    """One demonstration's rows as float64 arrays, column lookups by name (no per-abstraction
    DataFrame work: converting once is most of the cost of a short segment)."""

    def __init__(self, df: pl.DataFrame, plan: RunPlan):
        self.columns = plan.columns
        self.index = {c: i for i, c in enumerate(self.columns)}
        self.values = to_array(df, self.columns)
        self.segment = df["segment"].to_numpy()
        self.reward = (df[REWARD_COLUMN].cast(pl.Float64).to_numpy().astype(np.float64)
                       if plan.reward == "column" else None)
        self.plan = plan
        self._bands: dict[int, tuple[Basis, np.ndarray, np.ndarray]] = {}

    def visit_rows(self, segment: str) -> list[tuple[np.ndarray, np.ndarray]]:
        """[(row indices, rewards)] per visit of one segment (`visits`): each visit ends with
        the segment's end reward, and its returns do not run on into the next visit."""
        return [(idx, self.reward[idx] if self.reward is not None
                 else segment_rewards(len(idx)))
                for idx in visits(self.segment, segment)]

    def segment_visits(self, segment: str) -> list[tuple[np.ndarray, np.ndarray]]:
        """[(rows, rewards)] per visit of one segment (`visit_rows`)."""
        return [(self.values[idx], r) for idx, r in self.visit_rows(segment)]

    def band(self, basis: Basis, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """basis.band of the rows `idx`, cut from the band of every row of the table, made
        once per basis: a segment's rows are a few hundred, and the band of so few is mostly
        the cost of numpy's calls, paid again for every segment. Each row's band depends on
        that row alone, so the cut is the same numbers."""
        hit = self._bands.get(id(basis))
        if hit is None or hit[0] is not basis:
            cols, vals = basis.band(self.take(self.values, basis.columns))
            hit = self._bands[id(basis)] = (basis, cols, vals)
        return hit[1][idx], hit[2][idx]

    def take(self, rows: np.ndarray, columns: tuple[str, ...]) -> np.ndarray:
        return rows[:, [self.index[c] for c in columns]]


def demo_task(item: DemoItem) -> DemoResult:
    """Map: one demonstration -> its statistics (see module doc)."""
    plan = item.plan
    demo_id, df = load_demo(item.path, plan)
    arr = DemoArrays(df, plan)
    out = DemoResult(demo_id, item.path)
    for segment, index in segments_of(df):
        parts = arr.visit_rows(segment)
        # every row of the segment, in step order (the level moments)
        rows = (arr.values[parts[0][0]] if len(parts) == 1
                else np.vstack([arr.values[i] for i, _ in parts]))
        out.lengths[segment] = max(len(i) for i, _ in parts)   # the trends align visits
        out.visits[segment] = len(parts)
        out.segment_index[segment] = index
        for col in plan.level_columns:
            out.moments[(segment, col)] = Moments.of(rows[:, arr.index[col]])
        for a in plan.abstractions:
            total = None
            for vidx, r in parts:
                vrows = arr.values[vidx]
                cols, vals = arr.band(a.basis, vidx)
                policy = (None if a.policy_basis is None
                          else _policy_band(a.policy_basis, arr, vidx, plan))
                args = (cols, vals, a.basis.n_basis, arr.take(vrows, a.motor_columns), r,
                        plan.rho)
                method = _method(a.basis, plan)
                if not item.packed:
                    s = batch_stats(*args, method, plan.policy_weighting, policy)
                elif method == "live":   # the same bits as batch_stats', packed
                    s = Packed(*batch_stats_live(*args, plan.policy_weighting, policy),
                               a.basis.n_basis)
                else:
                    s = Packed(batch_stats(*args, method, plan.policy_weighting, policy), None,
                               a.basis.n_basis)
                if total is None:
                    total = s
                else:            # one demonstration, however many visits
                    (s.stats if item.packed else s).n_demos = 0
                    total = add_packed(total, s) if item.packed else total.add(s)
            out.stats[(segment, a.name)] = total
    return out


def _method(basis: Basis, plan: RunPlan) -> str:
    """The accumulation asked for, for an rbf basis; the linear basis is always dense (every
    function is live in every sample: there is no band to exploit)."""
    return plan.accumulation if basis.kind == "rbf" else "dense"


def _policy_band(basis: Basis, arr: DemoArrays, idx: np.ndarray, plan: RunPlan) -> PolicyBand:
    cols, vals = arr.band(basis, idx)
    return PolicyBand(cols, vals, basis.n_basis, _method(basis, plan))

"""The fit of every (segment, abstraction) as a map-reduce over demonstrations: the plan (the
library bound to the tables' columns, every abstraction's basis), the map (one chunk of one
held-out fold's demonstrations -> their summed Fig. 2 statistics), the reduce (the chunks
folded in task order into fold accumulators: memory flat in the number of demonstrations, the
same floating-point sums on 1 worker, N workers or Ray) and the solve of one pair from its
folds. select runs it over every space; refine over its `full` space."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sas_pipe.artifacts.features import (
    check_numeric,
    read_spec,
    sensor_and_motor,
    state_and_actions,
    without_columns,
)
from sas_pipe.constants import REWARD_COLUMN
from sas_pipe.engine import Engine, EngineConfig, iter_tasks
from sas_pipe.errors import InputFileError, SasPipeError
from sas_pipe.fitting.demo import AbstractionPlan, DemoItem, DemoResult, Moments, RunPlan, demo_task
from sas_pipe.model.basis import Basis
from sas_pipe.model.bootstrap import draw_scores
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.criteria import CRITERIA, HeldOut, Scores, heldout_scores
from sas_pipe.model.packed import Packed, add_packed, pack, pack_to, repack, unpack_to
from sas_pipe.model.stats import Solution, Stats, ridge_for, solve
from sas_pipe.programs.choose import library_programs
from sas_pipe.programs.library import load_library


def state_basis(kind: str, state: list[str] | tuple[str, ...], ranges: dict,
                 cfg: SelectConfig, ref: Path, name: str, option: str) -> Basis:
    """A basis of `kind` over abstraction `name`'s state columns: the rbf one needs every
    column's declared range (`option`: the option that asked for it, for the message)."""
    if kind == "linear":
        return Basis.linear(state)
    missing = [c for c in state if c not in ranges]
    if missing:
        raise InputFileError(ref, f"column {missing[0]!r} (abstraction {name!r}) has "
                             "no declared range in the 'sas_pipe.ranges' metadata; the "
                             f"{kind} basis ({option} {kind}) needs one (or use {option} linear)")
    bad = [c for c in state if not ranges[c][1] > ranges[c][0]]
    if bad:
        raise InputFileError(ref, f"declared range of {bad[0]!r} is {ranges[bad[0]]}: "
                             "needs lo < hi")
    if kind == "quadratic":
        return Basis.quadratic(state, ranges)
    return Basis.rbf(state, ranges, cfg.n_rbf, cfg.width_spacings, cfg.cutoff_widths)


def build_plan(paths: list[Path], cfg: SelectConfig, exclude: Sequence[str] = (),
               left_out_columns: Sequence[str] = ()) -> RunPlan:
    """Bind the library (less the abstractions in `exclude`) to the first table's columns
    (less `left_out_columns`, the columns of programs featurize left out of some tables, which
    no table is compared on) and build every abstraction's basis.

    The state of abstraction i is its sensor columns plus its motor program's m columns and
    the actions its a columns (`actions = "increment"`, the paper's), or the state its sensor
    columns alone and the actions its m columns (`"absolute"`). With a policy basis of its own
    (`cfg.distinct_policy_basis`) the policy's is built over the same state by the same rule."""
    ref = paths[0]
    spec = without_columns(read_spec(ref), left_out_columns)
    library = load_library(cfg.abstractions).without(exclude)
    resolved = library.resolve(spec.names)
    _, _, has_reward = sensor_and_motor(spec)
    if cfg.reward == "column" and not has_reward:
        raise InputFileError(ref, f"--reward column asked for, but the table has no "
                             f"{REWARD_COLUMN!r} column")
    ranges = spec.range_map
    plans = []
    for r in resolved:
        state, actions = state_and_actions(ref, r, cfg.actions)
        check_numeric(ref, spec, list(state) + list(actions) + list(r.level_columns))
        basis = state_basis(cfg.basis, state, ranges, cfg, ref, r.name, "--basis")
        own = cfg.distinct_policy_basis
        policy = (None if own is None
                  else state_basis(own, state, ranges, cfg, ref, r.name, "--policy-basis"))
        plans.append(AbstractionPlan(r.name, r.motor, basis, actions, r.level_columns,
                                     policy))
    return RunPlan(ref, spec, tuple(plans), cfg.rho, cfg.reward, cfg.accumulation,
                   policy_weighting=cfg.policy_weighting,
                   left_out_columns=tuple(left_out_columns),
                   undriven=undriven_channels(library, plans))


def undriven_channels(library, plans: Sequence[AbstractionPlan]
                      ) -> tuple[tuple[str, tuple[tuple[str, str], ...]], ...]:
    """Per motor program of the abstractions, the robot command channels it does not drive
    that another of their programs does, each as that program's level column (whose moments
    the map keeps) and how the robot holds the channel while the first runs
    (`MotorProgram.channels`). Only programs that name their channels take part."""
    used = list(dict.fromkeys(a.motor for a in plans))
    programs = {p.name: p for p in library_programs(library) if p.kind == "motor"}
    channels = {m: programs[m].channels() for m in used if m in programs}
    present = {c for a in plans for c in a.level_columns}
    out = []
    for motor in used:
        mine = channels.get(motor) or {}
        if not mine:
            continue
        driven = {ch for ch, _ in mine.values()}
        held: dict[str, tuple[str, str]] = {}
        for other in used:
            for col, (ch, hold) in (channels.get(other) or {}).items():
                if ch not in driven and ch not in held and col in present:
                    held[ch] = (col, hold)
        out.append((motor, tuple(held.values())))
    return tuple(out)


# Demonstrations per map task. A task folds its demonstrations (all of one held-out fold, in
# file order) into one partial sum and returns that, so the driver receives one set of
# statistics per task (about n_pairs x n_basis^2 floats, ~40 MB for the default library), not
# one per demonstration: with a process pool or Ray every result is pickled across, and per
# demonstration that transfer, not the fit, bounded the speed-up from more workers. The chunks
# depend only on the sorted file list, never on the engine or the number of workers, so the
# sums are added in the same order (and agree to the last bit) however the batch is run.
DEMOS_PER_TASK = 16


@dataclass(frozen=True)
class ChunkItem:
    """One map task: demonstrations `indices` (positions in the sorted file list) of one fold."""

    fold: int
    indices: tuple[int, ...]
    paths: tuple[Path, ...]
    plan: RunPlan


@dataclass
class Partial:
    """The statistics of one chunk of demonstrations, summed in file order."""

    fold: int
    # Stats while the chunk sums; Packed once chunk_task returns it (Reduced.fold_in unpacks)
    stats: dict[tuple[str, str], Stats | Packed] = field(default_factory=dict)
    moments: dict[tuple[str, str], Moments] = field(default_factory=dict)
    t_max: dict[str, int] = field(default_factory=dict)
    segment_index: dict[str, int] = field(default_factory=dict)
    visits: dict[str, int] = field(default_factory=dict)      # segment -> visits, summed
    demo_ids: list[tuple[str, Path]] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)    # table name -> why it is left out

    def add(self, res: DemoResult) -> None:
        self.demo_ids.append((res.demo_id, res.path))
        for key, s in res.stats.items():
            if key not in self.stats:
                self.stats[key] = s
            elif isinstance(s, Packed):
                self.stats[key] = add_packed(self.stats[key], s)
            else:
                self.stats[key].add(s)
        for key, m in res.moments.items():
            self.moments.setdefault(key, Moments()).add(m)
        for seg, T in res.lengths.items():
            self.t_max[seg] = max(self.t_max.get(seg, 0), T)
            self.segment_index.setdefault(seg, res.segment_index[seg])
            self.visits[seg] = self.visits.get(seg, 0) + res.visits.get(seg, 1)


def chunk_task(item: ChunkItem) -> Partial:
    """Map: a chunk of one fold's demonstrations -> their summed statistics, each packed to
    the functions its samples reach (`pack`: the driver restores the same bits). They are
    made and summed packed (`DemoItem.packed`, `add_packed`): the same bits as full arrays
    summed, then packed. A chunk of
    a few demonstrations reaches about a third of each basis, so it sends about a tenth of
    the bytes (39 MB a chunk for the default library unpacked, pickled through a pipe)."""
    out = Partial(item.fold)
    for path in item.paths:
        try:
            out.add(demo_task(DemoItem(path, item.plan, packed=True)))
        except SasPipeError as exc:   # this table only: the chunk's others go on
            out.failed[path.name] = str(exc)
    out.stats = {key: repack(st) if isinstance(st, Packed) else pack(st)
                 for key, st in out.stats.items()}
    return out


def chunk_items(paths: list[Path], plan: RunPlan, n_folds: int) -> list[ChunkItem]:
    """Demonstration i goes to fold i mod n_folds; each fold's list is cut into chunks of
    DEMOS_PER_TASK, in file order."""
    items = []
    for fold in range(n_folds):
        idx = list(range(fold, len(paths), n_folds))
        for start in range(0, len(idx), DEMOS_PER_TASK):
            chunk = tuple(idx[start:start + DEMOS_PER_TASK])
            items.append(ChunkItem(fold, chunk, tuple(paths[i] for i in chunk), plan))
    return items


@dataclass
class Reduced:
    """The reduce's state: fold accumulators and per-segment bookkeeping (no per-demo data).

    packed: each fold's sums as the map sent them, packed to the functions they reach
    (`Packed`): select builds its solve tasks from these (`fit_item_of`) without ever
    forming the full n_basis^2 arrays (~800 MB for the default library at 20 folds, and a
    second of the driver's time to allocate, fill and compact again). `folds`: the same sums
    unpacked (full arrays, the same bits), made on first use (refine, studies, tests)."""

    n_folds: int
    packed: list[dict[tuple[str, str], Packed]]
    moments: dict[tuple[str, str], Moments] = field(default_factory=dict)
    t_max: dict[str, int] = field(default_factory=dict)
    segment_index: dict[str, int] = field(default_factory=dict)
    visits: dict[str, int] = field(default_factory=dict)      # segment -> visits, all demos
    n_demos: int = 0
    demo_ids: dict[str, Path] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)     # table name -> cause
    _folds: list[dict[tuple[str, str], Stats]] | None = field(default=None, init=False,
                                                              repr=False, compare=False)

    @property
    def folds(self) -> list[dict[tuple[str, str], Stats]]:
        """Each fold's sums over the full basis (unpacked once, on first use)."""
        if self._folds is None:
            self._folds = [{key: s.unpacked() for key, s in f.items()} for f in self.packed]
        return self._folds

    def counts(self, key: tuple[str, str], n_folds: int | None = None
               ) -> tuple[int, int, float]:
        """(samples, demonstrations, summed weights) of `key` over the first `n_folds` folds
        (all by default), the weights summed in fold order."""
        n = n_demos = 0
        sw = 0.0
        for f in self.packed[:n_folds]:
            if key in f:
                s = f[key].stats
                n += s.n
                n_demos += s.n_demos
                sw += s.sw
        return n, n_demos, sw

    def reached(self, key: tuple[str, str], p: int) -> np.ndarray:
        """The functions of a p-function value basis some sample of `key` reaches: a
        positive diagonal in some fold's A (the trends need no others: TrendAccumulator)."""
        diag = np.zeros(p, dtype=bool)
        for f in self.packed:
            if key in f:
                diag |= f[key].diagonal() > 0
        return np.flatnonzero(diag)

    def fold_in(self, part: Partial) -> None:
        self.failed.update(part.failed)
        for demo_id, path in part.demo_ids:
            if demo_id in self.demo_ids:
                self.failed[path.name] = str(InputFileError(
                    path, f"demo_id {demo_id!r} appears in two tables (also "
                    f"{self.demo_ids[demo_id].name})"))
            self.demo_ids[demo_id] = path
        if self._folds is not None:
            raise RuntimeError("Reduced.fold_in after its folds were unpacked")
        f = self.packed[part.fold]
        for key, s in part.stats.items():
            if not isinstance(s, Packed):
                s = pack(s)
            if key in f:
                # the same sum of full arrays as before packing, packed again (`pack` keeps
                # every bit): a fold's second chunk (more than DEMOS_PER_TASK demonstrations)
                f[key] = pack(f[key].unpacked().copy().add(s.unpacked()))
            else:
                f[key] = s
        for key, m in part.moments.items():
            self.moments.setdefault(key, Moments()).add(m)
        for seg, T in part.t_max.items():
            self.t_max[seg] = max(self.t_max.get(seg, 0), T)
            self.segment_index.setdefault(seg, part.segment_index[seg])
            self.visits[seg] = self.visits.get(seg, 0) + part.visits.get(seg, 0)
        self.n_demos += len(part.demo_ids)


def reduce_demos(paths: list[Path], plan: RunPlan, cfg: SelectConfig,
                 engine: EngineConfig | Engine) -> Reduced:
    """Run the map over `paths` (chunks of one fold each) and fold the partial sums in task
    order."""
    n_folds = min(len(paths), cfg.heldout_folds)
    red = Reduced(n_folds, [{} for _ in range(n_folds)])
    items = chunk_items(paths, plan, n_folds)
    pending: dict[int, Partial] = {}
    nxt = 0
    for i, outcome in iter_tasks(chunk_task, items, engine, "select: fitting"):
        if not outcome.ok:
            raise SasPipeError(outcome.error)
        pending[i] = outcome.result
        # Fold strictly in task order: an out-of-order result waits (at most 2 x workers do).
        while nxt in pending:
            red.fold_in(pending.pop(nxt))
            nxt += 1
    return red


def policy_ridge(cfg: SelectConfig, held: HeldOut | None) -> tuple[float, float]:
    """(relative ridge of the policy fit, its held-out action error; NaN without folds)."""
    if cfg.policy_ridge is not None:
        if held is not None and cfg.policy_ridge in cfg.policy_ridges:
            return cfg.policy_ridge, float(held.policy[cfg.policy_ridges.index(
                cfg.policy_ridge)])
        return cfg.policy_ridge, math.nan
    if held is None or not np.isfinite(held.policy).any():
        return cfg.ridge, math.nan
    g = int(np.nanargmin(held.policy))     # the smallest ridge among equals: first in grid
    return cfg.policy_ridges[g], float(held.policy[g])


def fit_solution(folds: list[Stats], total: Stats, cfg: SelectConfig, with_rank: bool = True
                 ) -> tuple[HeldOut | None, float, float, Solution]:
    """(held-out errors or None with one fold, the policy's relative ridge, its held-out
    error, the solve) of one (segment, abstraction) from its fold sums and their total.

    With a policy basis of its own weighted like the value (rho), the value is solved as a
    run without the policy basis solves it: jointly with the value basis' policy when that
    run's policy ridge (chosen the same way, `HeldOut.value_basis_policy`) is the value's.
    So the value fit and every criterion are the same bit for bit (with uniform weights
    that run solves the value alone, as this one does).

    cfg.basis_support "data": the summed fit is over the functions its samples reach and each
    held-out fold's over those its training folds reach (`solve`, `heldout_scores`); the
    solution carries the kept functions (`Solution.support`, `policy_support`)."""
    shared = total.own_policy_basis and cfg.policy_weighting == "rho"
    held = (heldout_scores(folds, total, cfg.ridge, cfg.policy_ridges, shared,
                           support=cfg.basis_support)
            if len(folds) > 1 else None)
    pol_ridge, pol_err = policy_ridge(cfg, held)
    joint = False
    if shared:
        ref = None if held is None else HeldOut(held.value, held.value_basis_policy)
        ref_ridge, _ = policy_ridge(cfg, ref)
        joint = ridge_for(total.A, ref_ridge) == ridge_for(total.A, cfg.ridge)
    sol = solve(total, cfg.ridge, with_rank=with_rank, policy_ridge=pol_ridge, value_joint=joint,
                support=cfg.basis_support)
    return held, pol_ridge, pol_err, sol


@dataclass(frozen=True)
class FitItem:
    """One (segment, abstraction)'s solves as an engine task: its per-fold statistics (zeros
    where a fold has none of its samples; `present` marks the others), and the settings.

    live: when not None, the folds' value-basis arrays are packed to these functions (the
    others were exact +0.0 in every fold: `fit_item`), and `full_folds()` restores them bit
    for bit, so that a worker receives ~(live / p)^2 of the bytes (392 MB for the default
    library at 20 demonstrations unpacked, pickled, piped and unpickled)."""

    folds: tuple[Stats, ...]
    present: tuple[bool, ...]
    cfg: SelectConfig
    boot: np.ndarray | None        # the bootstrap's fold multiplicities, or None: no draws
    live: np.ndarray | None = None
    p: int = 0                     # the value basis' n_basis when packed
    # refit each bootstrap draw (the win rates' draws); False: the held-out folds' draws only
    # (FOLD_DRAWS: what the learning curve's decisions read), no refit
    refit: bool = True

    def full_folds(self) -> list[Stats]:
        if self.live is None:
            return list(self.folds)
        return [unpack_to(f, self.live, self.p) for f in self.folds]


def fit_item(folds: tuple[Stats, ...], present: tuple[bool, ...], cfg: SelectConfig,
             boot: np.ndarray | None) -> FitItem:
    """A FitItem with its folds packed to the functions some sample reaches, when that loses
    nothing (else unpacked): the worker's numbers are the same bits either way."""
    p = folds[0].A.shape[0]
    diag = np.zeros(p, dtype=bool)
    for f in folds:
        diag |= np.diagonal(f.A) != 0
    idx, dead = np.flatnonzero(diag), np.flatnonzero(~diag)
    if len(dead) == 0:
        return FitItem(folds, present, cfg, boot)
    packed = [pack_to(f, idx, dead) for f in folds]
    if any(f is None for f in packed):
        return FitItem(folds, present, cfg, boot)
    return FitItem(tuple(packed), present, cfg, boot, idx, p)


def fit_item_of(folds: Sequence[Packed | None], zero: Stats, cfg: SelectConfig,
                boot: np.ndarray | None) -> FitItem:
    """fit_item of the unpacked folds (`zero` where a fold is None: none of its samples),
    present = not None, built from the packed folds without unpacking them: the same
    FitItem, bit for bit (a packed fold's entries outside its functions are +0.0, as are
    those of its restriction to any superset of them)."""
    present = tuple(f is not None for f in folds)
    p = zero.A.shape[0]
    diag = np.zeros(p, dtype=bool)
    for f in folds:
        if f is not None:
            diag |= f.diagonal() != 0
    idx, dead = np.flatnonzero(diag), np.flatnonzero(~diag)
    if len(dead) == 0:
        return fit_item(tuple(zero if f is None else f.unpacked() for f in folds), present,
                        cfg, boot)
    out = []
    for f in folds:
        if f is None:
            out.append(pack_to(zero, idx, dead))
        elif f.live is None:
            out.append(pack_to(f.stats, idx, dead))
        else:
            # its own functions placed among idx, zeros elsewhere
            out.append(unpack_to(f.stats, np.searchsorted(idx, f.live), len(idx)))
        if out[-1] is None:    # some entry outside idx is not +0.0: as fit_item, unpacked
            return fit_item(tuple(zero if f is None else f.unpacked() for f in folds),
                            present, cfg, boot)
    return FitItem(tuple(out), present, cfg, boot, idx, p)


@dataclass(frozen=True)
class PackedFolds:
    """One (segment, abstraction)'s folds as the reduce holds them (`Packed`, None where a
    fold has none of its samples), for a solve task to lay out itself: `full_folds`, each
    fold over the full basis, the same bits as the FitItem of `item` (fit_item_of) restores,
    without laying them out over the union of their functions first. The driver then
    neither lays them out (a quarter second of its time for the default library, with the
    workers idle) nor sends the union's zeros. `zero`: the statistics of no samples, sent
    only when some fold is None."""

    folds: tuple[Packed | None, ...]
    zero: Stats | None
    cfg: SelectConfig

    @classmethod
    def of(cls, folds: Sequence[Packed | None], zero: Stats, cfg: SelectConfig) -> PackedFolds:
        return cls(tuple(folds), zero if any(f is None for f in folds) else None, cfg)

    def item(self) -> FitItem:
        zero = self.zero
        if zero is None:    # every fold present: only its shapes are read (fit_item_of)
            first = next(f for f in self.folds if f is not None)
            s = first.stats
            zero = Stats.zeros(first.p, s.c.shape[1],
                               s.Ap.shape[0] if s.own_policy_basis else None)
        return fit_item_of(self.folds, zero, self.cfg, None)

    @property
    def present(self) -> tuple[bool, ...]:
        return tuple(f is not None for f in self.folds)

    def full_folds(self) -> list[Stats]:
        """Every fold unpacked (`Packed.unpacked`: the same bits as `item().full_folds()`,
        whose entries outside a fold's functions are +0.0 as well), `zero` for a None."""
        return [self.zero if f is None else f.unpacked() for f in self.folds]

    def n_live(self) -> int:
        """The functions some fold reaches: a non-zero diagonal (FitItem.live's length)."""
        here = [f for f in self.folds if f is not None]
        if not here:
            return 0
        return len(np.unique(np.concatenate([
            f.live if f.live is not None else np.flatnonzero(f.diagonal() != 0)
            for f in here])))


@dataclass(frozen=True)
class FitResult:
    """row: the selection.parquet columns of the fit; w, w_pi: its weights over every
    declared function; support, policy_support: the kept functions of the value basis and of
    a policy in its own basis (None: all: `Basis.with_support`)."""

    row: dict
    w: np.ndarray
    w_pi: np.ndarray
    draws: dict[str, np.ndarray] | None
    support: np.ndarray | None = None
    policy_support: np.ndarray | None = None
    # (K,) each held-out fold's value error (None with one fold): the sign test's
    # (select.decide)
    fold_errors: np.ndarray | None = None


# The key of FitResult.draws holding the resampled held-out folds (select.decide).
FOLD_DRAWS = "heldout_folds"


def fit_task(item: FitItem) -> FitResult:
    """The held-out folds, the summed fit and the bootstrap draws of one (segment,
    abstraction). They ran serially in the driver (the held-out folds alone are a value and a
    policy-grid solve per fold: 8400 solves of 200 x 200 for 20 abstractions in 6 segments at
    10 folds); as tasks they spread over the workers, with the same numbers (BLAS is
    single-threaded in every task and in the driver, sas_pipe.engine). It lives here, not in
    the stage, so that a worker unpickling it imports the model alone (the stage's outputs
    import scipy.stats, a second of every worker's start-up)."""
    cfg = item.cfg
    folds = item.full_folds()
    total = folds[0].zeros_like()    # shaped as the folds (a policy basis of its own too)
    for f, here in zip(folds, item.present):   # fold order: deterministic
        if here:
            total.add(f)
    held, pol_ridge, pol_err, sol = fit_solution(folds, total, cfg)
    scores = Scores(e_value=sol.e_value, q=total.q, sw=total.sw, edf=sol.edf,
                    heldout=held.value if held is not None else math.nan)
    row = {"e_value": sol.e_value, "e_policy": sol.e_policy, "rss_value": sol.rss,
           **{c.column: c.score(scores) for c in CRITERIA.values()},
           "heldout_policy": pol_err, "policy_ridge": pol_ridge,
           "policy_ridge_abs": sol.policy_ridge_abs, "edf_value": sol.edf,
           "singular": sol.singular, "rank_A": sol.rank, "n_kept": sol.n_kept,
           "ridge_abs": sol.ridge_abs}
    drawn = None
    if item.boot is not None:
        drawn = draw_scores(folds, item.boot, cfg.ridge, sol.edf) if item.refit else {}
    if drawn is not None and held is not None and held.value_folds is not None:
        # the paired resampling of the full fit's held-out folds: each draw the sum of the
        # drawn folds' held-out errors, weighted by how often each was drawn (no refit)
        drawn[FOLD_DRAWS] = item.boot @ held.value_folds
    return FitResult(row, sol.w, sol.w_pi, drawn, sol.support, sol.policy_support,
                     held.value_folds if held is not None else None)


@dataclass(frozen=True)
class FitGroup:
    """Every rung's solves of one (segment, abstraction) as one engine task: `item` carries
    all the folds (packed once), `rungs` the fold counts k to fit on (the first k folds) with
    each one's bootstrap multiplicities (or None). The learning curve's rungs share the
    folds, so they are sent once, not once per rung; each rung's numbers are those of a
    FitItem of its first k folds, bit for bit."""

    item: FitItem | PackedFolds     # PackedFolds: laid out by the task (the same FitItem)
    rungs: tuple[tuple[int, np.ndarray | None], ...]
    # per rung: refit its bootstrap draws (FitItem.refit); None: every rung does
    refit: tuple[bool, ...] | None = None


def fit_group_task(group: FitGroup) -> list[FitResult]:
    """The FitResult of every rung of a FitGroup, in its order (fit_task on each)."""
    item = group.item
    folds = tuple(item.full_folds())
    present = item.present
    refit = group.refit or (True,) * len(group.rungs)
    return [fit_task(FitItem(folds[:k], present[:k], item.cfg, boot, refit=r))
            for (k, boot), r in zip(group.rungs, refit)]

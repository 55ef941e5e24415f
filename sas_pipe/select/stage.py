"""select(run_dir, cfg, engine): the stage, as a map-reduce over demonstrations.

map: per chunk of up to DEMOS_PER_TASK demonstrations of one held-out fold, the Fig. 2
statistics of every (segment, abstraction) of each (demo.demo_task), summed in file order
(chunk_task). reduce: the chunks' sums, folded strictly in task order whatever order the engine
returns them in (the chunks depend only on the sorted file list, so 1 worker, N workers and Ray
give the same floating-point sums), into at most `heldout_folds` fold accumulators: memory does
not grow with the number of demonstrations. Then one solve per (segment, abstraction), the criteria, the selection, the
trends (a second pass, trends.trend_task) and the outputs.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl
from threadpoolctl import threadpool_limits

from sas_pipe.artifacts import selection as O
from sas_pipe.artifacts.features import (
    TableSpec,
    feature_tables,
    left_out,
    left_out_line,
    n_table_rows,
    no_labels_fix,
    provenance,
    read_spec,
    stale_tables,
    unlabelled_rows,
    without_columns,
)
from sas_pipe.artifacts.run_robot import with_robot_library
from sas_pipe.artifacts.segments import SEGMENTS_PATH, load_segments
from sas_pipe.batch import Batch
from sas_pipe.digests import code_digest_of, file_digest
from sas_pipe.engine import Engine, EngineConfig, run_tasks
from sas_pipe.errors import InputFileError, RunDirError, SasPipeError
from sas_pipe.fitting.demo import (
    AbstractionPlan,
    RunPlan,
    held_but_moved,
    motor_activity,
    phase_level,
)
from sas_pipe.fitting.mapreduce import (
    FOLD_DRAWS,
    FitGroup,
    PackedFolds,
    Reduced,
    build_plan,
    fit_group_task,
    reduce_demos,
)
from sas_pipe.fitting.tasks import solve_task
from sas_pipe.fitting.trends import (
    TrendItem,
    TrendPart,
    TrendResult,
    bytes_per_abstraction,
    flush_bytes,
    trend_task,
)
from sas_pipe.fsutil import (
    atomic_directory,
    check_directory_target,
    remove_stale_temps,
    update_manifest,
    write_json_atomic,
)
from sas_pipe.model.bootstrap import BOOT_CRITERIA, draws, win_rates
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.criteria import CRITERIA
from sas_pipe.programs.library import load_library
from sas_pipe.robot.registry import skills_naming
from sas_pipe.runlock import locks_run
from sas_pipe.select.config import (  # noqa: F401  (WORKER_BASE_MB: its old home)
    TASK_MODULE,
    WORKER_BASE_MB,
    WORKER_PRELOAD,
    worker_memory_mb,
)
from sas_pipe.select.curve import CURVE_SCHEMA, curve_rungs, more_demos
from sas_pipe.select.decide import decide_segment


def ordered_segments(red: Reduced) -> list[tuple[str, int]]:
    """Segments to report: the data's, and every skill of the robot whose skills the data's
    names are (`skills_naming`: a skill absent from every demonstration is reported as empty,
    not dropped)."""
    seen = sorted(red.segment_index.items(), key=lambda kv: (kv[1], kv[0]))
    skills = skills_naming(s for s, _ in seen)
    if skills is not None:
        return [(s, red.segment_index.get(s, i)) for i, s in enumerate(skills)]
    return seen


def _activity(red: Reduced, plan: RunPlan, segment: str, a: AbstractionPlan) -> float:
    return motor_activity(red.moments, segment, a.level_columns, plan.ref_spec.range_map)


def effective_criterion(cfg: SelectConfig, n_folds: int) -> str:
    """The criterion that selects: the configured one, except that with a single
    demonstration there is no held-out error and the paper's in-sample e_value decides."""
    return "paper" if cfg.criterion == "heldout" and n_folds < 2 else cfg.criterion


@dataclass(frozen=True)
class Summary:
    """summarise's result: the selection table, the fits, the selected space per segment, the
    per-segment verdicts (selection.json's `verdicts`) and the learning curve (curve.parquet)."""

    selection: pl.DataFrame
    fits: list[O.Fit]
    chosen: dict[str, str | None]
    verdicts: dict[str, dict]
    curve: pl.DataFrame


def _base_rows(red: Reduced, plan: RunPlan, cfg: SelectConfig, segment: str, seg_index: int,
               n_folds: int) -> list[dict]:
    """One row per abstraction of a segment, from the first `n_folds` folds: counts, the
    eligibility (from every demonstration's moments: the same for every rung of the curve) and
    the flags of an empty or inactive space."""
    rows = []
    for a in plan.abstractions:
        key = (segment, a.name)
        n, n_demos, sw = red.counts(key, n_folds)   # sw in fold order, as the total's sum
        activity = _activity(red, plan, segment, a)
        # a command the program leaves to the robot's hold, yet the demonstrations move it
        moved = (held_but_moved(red.moments, segment, plan.undriven_of(a.motor),
                                plan.ref_spec.range_map, cfg.motor_active_frac)
                 if cfg.motor_coverage else [])
        eligible = n > 0 and activity > cfg.motor_active_frac and not moved
        row = {"segment": segment, "segment_index": seg_index, "abstraction": a.name,
               "motor": a.motor, "basis": a.basis.kind, "n_basis": a.basis.n_basis,
               "n_state": len(a.basis.columns), "n_demos": n_demos, "n_samples": n,
               "weight_sum": sw, "eligible": eligible, "motor_activity": activity,
               "flags": []}
        if n == 0:
            row["flags"].append("empty")
            row.update(e_value=math.nan, e_policy=math.nan, rss_value=math.nan,
                       bic=math.nan, heldout=math.nan, heldout_policy=math.nan,
                       policy_ridge=math.nan, policy_ridge_abs=0.0, edf_value=math.nan,
                       singular=False, rank_A=0, ridge_abs=0.0)
        elif activity <= cfg.motor_active_frac:
            row["flags"].append("inactive_motor")
        elif moved:
            row["flags"].append("holds_moved_command")
        rows.append(row)
    return rows


@dataclass(frozen=True)
class Solves:
    """The learning curve's and the full fit's solves, laid out as engine tasks: one FitGroup
    per (segment, abstraction) with samples (all its rungs: the folds are sent once), and per
    (rung, segment) the rows and where each abstraction's result is: (task, rung position)
    or None (no samples in the rung's folds)."""

    rungs: list[int]
    jobs: list[FitGroup]
    laid: list[tuple[int, str, list[dict], list[tuple[int, int] | None]]]

    def solved(self, results: list[list]) -> list[tuple[int, str, list[dict], list]]:
        """[(rung, segment, rows, fit results or None)] from the tasks' results."""
        return [(k, segment, rows, [results[j[0]][j[1]] if j is not None else None
                                    for j in idx])
                for k, segment, rows, idx in self.laid]


def plan_solves(red: Reduced, plan: RunPlan, cfg: SelectConfig, rungs: list[int]) -> Solves:
    """For each rung (a number of folds, the first ones), every segment's rows; the solves of
    all the rungs of one (segment, abstraction) are one task (`Solves`)."""
    boots = {k: (draws(k, cfg.bootstrap_draws, cfg.bootstrap_seed)
                 if k > 1 and cfg.bootstrap_draws > 0 else None) for k in rungs}
    segments = ordered_segments(red)
    rows = {(k, segment): _base_rows(red, plan, cfg, segment, seg_index, k)
            for k in rungs for segment, seg_index in segments}
    where: dict[tuple[int, str, int], tuple[int, int]] = {}
    jobs: list[FitGroup] = []
    k_all = max(rungs)
    # the learning curve's rungs decide on the held-out folds' draws alone (heldout with
    # equivalence_draws folds): their refits, only the win rates' (not in curve.parquet), are
    # not made
    curve_refits = not (cfg.criterion == "heldout" and cfg.equivalence_draws == "folds")
    for segment, _ in segments:
        for i, a in enumerate(plan.abstractions):
            todo = []
            for k in rungs:
                row = rows[(k, segment)][i]
                if row["n_samples"] == 0:
                    continue
                where[(k, segment, i)] = (len(jobs), len(todo))
                todo.append((k, boots[k] if boots[k] is not None and row["eligible"] else None))
            if not todo:
                continue
            key = (segment, a.name)
            # unpacked by the task (PackedFolds.full_folds), not laid out here while the workers wait
            folds = [f.get(key) for f in red.packed[:k_all]]
            jobs.append(FitGroup(PackedFolds.of(folds, a.zero_stats(), cfg), tuple(todo),
                                 tuple(k == k_all or curve_refits for k, _ in todo)))
    laid = [(k, segment, rows[(k, segment)],
             [where.get((k, segment, i)) for i in range(len(plan.abstractions))])
            for k in rungs for segment, _ in segments]
    return Solves(rungs, jobs, laid)


def _outcomes(outcomes: list) -> list:
    for o in outcomes:
        if not o.ok:
            raise SasPipeError(o.error)
    return [o.result for o in outcomes]


def _decide(rows: list[dict], results: list, cfg: SelectConfig, criterion: str,
            n_folds: int) -> str | None:
    """Fill one segment's rows from its fit results, then rank and decide (select.decide)."""
    booted = False
    for r, res in zip(rows, results):
        if res is None:
            continue
        r.update(res.row)
        if res.row["singular"]:
            r["flags"].insert(0, "singular")
        booted = booted or res.draws is not None
    elig = np.array([r["eligible"] for r in rows], dtype=bool)
    scores = [res.draws if res is not None else None for res in results]
    # the refitted draws (a learning-curve rung's draws may be the held-out folds' alone)
    refits = [d if d is not None and all(c in d for c in BOOT_CRITERIA) else None
              for d in scores]
    rates = win_rates(refits, elig) if any(d is not None for d in refits) else None
    for i, r in enumerate(rows):
        for c in BOOT_CRITERIA:
            r[f"win_rate_{c}"] = float(rates[c][i]) if rates is not None else math.nan
    key = FOLD_DRAWS if criterion == "heldout" and cfg.equivalence_draws == "folds" else criterion
    crit_draws = ([s[key] if s is not None and key in s else None for s in scores]
                  if booted else None)
    folds = ([res.fold_errors if res is not None else None for res in results]
             if criterion == "heldout" else None)
    return decide_segment(rows, cfg, criterion, crit_draws, n_folds, folds)


def rungs_of(red: Reduced, cfg: SelectConfig) -> list[int]:
    """The fold counts decided on: the learning curve's (with a bootstrap), then all."""
    return (curve_rungs(red.n_folds) if cfg.learning_curve and cfg.bootstrap_draws > 0
            else []) + [red.n_folds]


def summarise(red: Reduced, plan: RunPlan, cfg: SelectConfig,
              engine: EngineConfig | Engine | None = None, *,
              solves: Solves | None = None, results: list[list] | None = None) -> Summary:
    """Fit, rank and decide every segment on all the folds; and, with the learning curve, on
    the first 3, 5, 10, ... of them. `solves` and `results`: the tasks and their results,
    when run already (select runs them in one batch with the trends)."""
    rungs = rungs_of(red, cfg)
    if solves is None:
        solves = plan_solves(red, plan, cfg, rungs)
    if results is None:
        results = _outcomes(run_tasks(fit_group_task, solves.jobs,
                                      engine or EngineConfig(progress=False), "select: solving"))
    solved = solves.solved(results)
    rows: list[dict] = []
    fits: list[O.Fit] = []
    chosen: dict[str, str | None] = {}
    curve_rows: list[dict] = []
    points: dict[str, list[tuple[int, int]]] = {}
    verdicts: dict[str, dict] = {}
    for k, segment, seg_rows, results in solved:
        pick = _decide(seg_rows, results, cfg, effective_criterion(cfg, k), k)
        members = [r["abstraction"] for r in seg_rows if r["equivalent"]]
        n_demos = max((r["n_demos"] for r in seg_rows), default=0)
        if pick is not None:
            points.setdefault(segment, []).append((n_demos, len(members)))
        for r in seg_rows:
            curve_rows.append({"segment": segment, "segment_index": r["segment_index"],
                               "n_folds": k, "n_demos": n_demos,
                               "abstraction": r["abstraction"], "eligible": r["eligible"],
                               "p_best": r["p_best"], "equivalent": r["equivalent"],
                               "selected": r["selected"], "verdict": r["verdict"],
                               "set_size": len(members)})
        if k != red.n_folds:
            continue
        for a, r, res in zip(plan.abstractions, seg_rows, results):
            if res is not None:
                fits.append(O.Fit(segment, a.name, a.motor, a.basis.with_support(res.support),
                                  a.motor_columns, res.w, res.w_pi,
                                  None if a.policy_basis is None
                                  else a.policy_basis.with_support(res.policy_support)))
        chosen[segment] = pick
        n_eligible = sum(r["eligible"] for r in seg_rows)
        verdicts[segment] = {
            "verdict": seg_rows[0]["verdict"], "equivalent": members, "selected": pick,
            "n_demos": n_demos, "n_folds": k, "n_eligible": n_eligible,
            "more_demos": (more_demos(points.get(segment, []), n_eligible)
                           if seg_rows[0]["verdict"] != "clear" else None)}
        rows.extend(seg_rows)
    for r in rows:
        r["flags"] = ",".join(r["flags"])
    curve = (pl.DataFrame(curve_rows, schema=CURVE_SCHEMA, orient="row") if len(rungs) > 1
             else pl.DataFrame(schema=CURVE_SCHEMA))
    return Summary(selection_frame(rows), fits, chosen, verdicts, curve)


_SCHEMA = {
    "segment": pl.String, "segment_index": pl.Int32, "abstraction": pl.String,
    "motor": pl.String, "basis": pl.String, "n_basis": pl.Int64, "n_demos": pl.Int64,
    "n_samples": pl.Int64, "weight_sum": pl.Float64, "e_value": pl.Float64,
    "e_policy": pl.Float64, "rss_value": pl.Float64, "bic": pl.Float64, "heldout": pl.Float64,
    "heldout_policy": pl.Float64, "edf_value": pl.Float64, "policy_ridge": pl.Float64,
    "policy_ridge_abs": pl.Float64,
    "eligible": pl.Boolean, "motor_activity": pl.Float64, "rank": pl.Int64,
    "selected": pl.Boolean, "criterion": pl.String, "score": pl.Float64,
    "win_rate": pl.Float64, "win_rate_paper": pl.Float64, "win_rate_bic": pl.Float64,
    "win_rate_heldout": pl.Float64, "p_best": pl.Float64, "p_not_worse": pl.Float64,
    "equivalent": pl.Boolean, "folds_worse": pl.Int64, "folds_compared": pl.Int64,
    "excess_lo": pl.Float64, "excess_median": pl.Float64,
    "excess_hi": pl.Float64, "n_state": pl.Int64, "verdict": pl.String, "margin": pl.Float64,
    "margin_rel": pl.Float64, "near_tie": pl.Boolean, "rank_paper": pl.Int64,
    "rank_bic": pl.Int64, "rank_heldout": pl.Int64, "singular": pl.Boolean,
    "rank_A": pl.Int64, "n_kept": pl.Int64, "ridge_abs": pl.Float64, "flags": pl.String,
}


def _with_criteria(schema: dict) -> dict:
    """`schema` with the columns of every registered criterion (model/criteria.py): a
    criterion beyond the three named above gets its score, rank and win-rate columns."""
    for name, c in CRITERIA.items():
        schema.setdefault(c.column, pl.Float64)
        schema.setdefault(f"win_rate_{name}", pl.Float64)
        schema.setdefault(f"rank_{name}", pl.Int64)
    return schema


_SCHEMA = _with_criteria(_SCHEMA)


def selection_frame(rows: list[dict]) -> pl.DataFrame:
    """selection.parquet's table from ranked rows (flags joined by commas)."""
    return pl.DataFrame([{k: r.get(k) for k in _SCHEMA} for r in rows], schema=_SCHEMA,
                        orient="row") if rows else pl.DataFrame(schema=_SCHEMA)


TRENDS_SCHEMA = {"segment": pl.String, "abstraction": pl.String, "step": pl.Int64,
                 "steps_to_end": pl.Int64, "error": pl.Float64, "n_samples": pl.Int64}


@dataclass(frozen=True)
class Trends:
    """The trend pass laid out as engine tasks: `items`, and the (segment, abstraction) order
    of trends.parquet's rows (segment order, then library order)."""

    items: list[TrendItem]
    order: list[tuple[str, str]]
    work: float        # the items' estimated cost (trend_work)


# A trend step's fixed cost beyond its arithmetic (its calls into BLAS and LAPACK, about
# 50 us), in floating-point operations: measured, the trends and the solves of 20
# demonstrations of the default library take about the same CPU time (3 s each).
TREND_STEP_FLOPS = 2e5


def trend_work(t_max: int, q: int, n_demos: int) -> float:
    """The estimated cost of one abstraction's trends in a segment (floating-point operations:
    a rank-n_demos update of q x q per step, a Cholesky factorisation and two triangular
    solves per step, and each step's fixed cost)."""
    return t_max * (q * q * (n_demos + q / 3.0 + 2.0) + TREND_STEP_FLOPS)


def plan_trends(paths: list[Path], plan: RunPlan, red: Reduced, cfg: SelectConfig,
                n_items: int) -> Trends:
    """Trend tasks over parts (a segment, a group of abstractions), packed into about
    `n_items` tasks where the memory budget allows, so that each task reads every table once
    for all its parts. The grouping changes no number: every abstraction has its own
    accumulator."""
    # (part, bytes held, bytes of its largest flush, work)
    parts: list[tuple[TrendPart, int, int, float]] = []
    budget = cfg.trend_memory_mb * 2 ** 20
    for segment, _ in ordered_segments(red):
        t_max = red.t_max.get(segment, 0)
        if t_max == 0:
            continue
        group: list[int] = []
        lives: list[np.ndarray] = []
        used, peak, work = 0, 0, 0.0
        for i, a in enumerate(plan.abstractions):
            live = red.reached((segment, a.name), a.basis.n_basis)
            n_visits = red.visits.get(segment, red.n_demos)
            need = bytes_per_abstraction(t_max, len(live), n_visits, a.basis.nnz_per_sample)
            flush = flush_bytes(t_max, len(live), n_visits)
            if group and used + need + max(peak, flush) > budget:
                parts.append((TrendPart(segment, tuple(group), t_max, tuple(lives)), used, peak,
                              work))
                group, lives, used, peak, work = [], [], 0, 0, 0.0
            group.append(i)
            lives.append(live)
            used += need
            peak = max(peak, flush)
            work += trend_work(t_max, len(live), red.n_demos)
        if group:
            parts.append((TrendPart(segment, tuple(group), t_max, tuple(lives)), used, peak,
                          work))
    # Consecutive parts share a task up to the memory budget and an equal share of the work.
    total = sum(w for *_, w in parts)
    share = total / max(1, n_items)
    items, cur, used, peak, work = [], [], 0, 0, 0.0
    for part, need, flush, w in parts:
        if cur and (used + need + max(peak, flush) > budget or work >= share):
            items.append(TrendItem(tuple(cur), tuple(paths), plan, cfg.ridge))
            cur, used, peak, work = [], 0, 0, 0.0
        cur.append(part)
        used += need
        peak = max(peak, flush)
        work += w
    if cur:
        items.append(TrendItem(tuple(cur), tuple(paths), plan, cfg.ridge))
    order = [(p.segment, plan.abstractions[i].name) for p, *_ in parts for i in p.abstractions]
    return Trends(items, order, total)


def trends_frame(trends: Trends, results: list[list[TrendResult]]) -> pl.DataFrame:
    """trends.parquet's table from the trend tasks' results (in any order)."""
    frames: dict[tuple[str, str], pl.DataFrame] = {}
    for res_list in results:
        for res in res_list:
            for name, err in res.errors.items():
                frames[(res.segment, name)] = pl.DataFrame({
                    "segment": [res.segment] * len(err), "abstraction": [name] * len(err),
                    "step": np.arange(len(err), dtype=np.int64),
                    "steps_to_end": np.arange(len(err) - 1, -1, -1, dtype=np.int64),
                    "error": err, "n_samples": res.n_samples})
    if not frames:
        return pl.DataFrame(schema=TRENDS_SCHEMA)
    return pl.concat([frames[k] for k in trends.order]).cast(TRENDS_SCHEMA)


def compute_trends(paths: list[Path], plan: RunPlan, red: Reduced, cfg: SelectConfig,
                   engine: EngineConfig | Engine) -> pl.DataFrame:
    """The second pass alone: the trend tasks (`plan_trends`), as many as there are
    workers where the memory budget allows."""
    workers = (engine if isinstance(engine, Engine) else Engine(engine)).workers  # the default
    trends = plan_trends(paths, plan, red, cfg, workers)
    return trends_frame(trends, _outcomes(run_tasks(trend_task, trends.items, engine,
                                                    "select: trends")))


def fit_work(solves: Solves) -> float:
    """The estimated cost of the solves (floating-point operations, as trend_work's): per
    rung, a factorisation of the live functions per held-out fold and per distinct bootstrap
    draw, and an eigendecomposition of the summed fit."""
    total = 0.0
    for g in solves.jobs:
        if isinstance(g.item, PackedFolds):
            q = g.item.n_live()
        else:
            q = len(g.item.live) if g.item.live is not None else g.item.folds[0].A.shape[0]
        for (k, boot), refit in zip(g.rungs, g.refit or (True,) * len(g.rungs)):
            n = k + (len(boot) if boot is not None and refit else 0)
            total += (n / 3.0 + 10.0) * q ** 3
    return total


def solve_and_trend(paths: list[Path], plan: RunPlan, red: Reduced, cfg: SelectConfig,
                    pool: Engine) -> tuple[Summary, pl.DataFrame]:
    """The solves and the trends as one batch of tasks: the trends first (they are the longest
    tasks), then the solves, which the other workers take while the trends run. The trend
    pass is split into as many tasks as its share of the estimated work earns of the workers
    (each task reads every table once, so fewer tasks read less), at least one."""
    solves = plan_solves(red, plan, cfg, rungs_of(red, cfg))
    trends = Trends([], [], 0.0)
    if cfg.trends:
        t_work = plan_trends(paths, plan, red, cfg, 1).work
        f_work = fit_work(solves)
        share = t_work / (t_work + f_work) if t_work + f_work > 0 else 1.0
        trends = plan_trends(paths, plan, red, cfg, max(1, round(pool.workers * share)))
    out = _outcomes(run_tasks(solve_task, [*trends.items, *solves.jobs], pool,
                              "select: solving"))
    n = len(trends.items)
    frame = trends_frame(trends, out[:n]) if cfg.trends else pl.DataFrame(schema=TRENDS_SCHEMA)
    return summarise(red, plan, cfg, pool, solves=solves, results=out[n:]), frame


@dataclass(frozen=True)
class SelectResult:
    selection: pl.DataFrame
    chosen: dict[str, str | None]
    out_dir: Path
    criterion: str = "heldout"     # the criterion that selected (see effective_criterion)
    n_demos: int = 0               # the demonstrations (tables) the selection is over
    left_out: dict[str, str] = field(default_factory=dict)   # tables that failed, and why
    up_to_date: bool = False       # nothing changed since the selection was made: not redone
    # abstractions left out of every table, and why (a program some logs could not feed)
    left_out_abstractions: dict[str, str] = field(default_factory=dict)

    def left_out_line(self) -> str | None:
        """One warning naming the abstractions left out of every table, None if none."""
        return left_out_line(self.left_out_abstractions)


_CODE_DIGEST: list[str] = []     # code_digest's, once taken (here or by a worker)


def code_digest() -> str:
    """Digest of the code a selection is computed by: this module and every sas_pipe module it
    imports, transitively (the fit, the statistics, the bases, the table readers). A selection
    made by other code is recomputed even when the version number did not change."""
    if not _CODE_DIGEST:
        _CODE_DIGEST.append(_digest_of([Path(__file__)]))
    return _CODE_DIGEST[0]


# code_digest's computation as an engine task (a worker takes it: `Engine.submit`), named by
# sas_pipe.digests alone, so that a worker does not import this module to run it
_digest_of = functools.partial(code_digest_of, data_files=())


def _json(obj: object) -> object:
    """`obj` as it reads back from selection.json (tuples as lists, keys as strings)."""
    return json.loads(json.dumps(obj))


def up_to_date(out: Path, inputs: dict, cfg: SelectConfig) -> SelectResult | None:
    """The selection in `out`, if it was made from these inputs (the tables' and library's
    SHA-256), this config and this code, with no table left out (a left-out table is a failed
    item, reported again by recomputing); else None."""
    files = [out / name for name in (O.SUMMARY_FILE, O.SELECTION_FILE, O.FITS_FILE,
                                     O.TRENDS_FILE, O.CURVE_FILE)]
    if not all(f.is_file() for f in files):
        return None
    try:
        summary = json.loads(files[0].read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if (not isinstance(summary, dict) or summary.get("left_out")
            or summary.get("inputs") != _json(inputs)
            or summary.get("config") != _json(cfg.to_dict())
            or summary.get("code") != code_digest()):
        return None
    try:
        selection = pl.read_parquet(files[1])
    except (OSError, pl.exceptions.PolarsError):
        return None
    return SelectResult(selection, dict(summary.get("chosen", {})), out,
                        summary.get("criterion", cfg.criterion), int(summary.get("n_demos", 0)),
                        {}, up_to_date=True,
                        left_out_abstractions=dict(summary.get("left_out_abstractions") or {}))


@locks_run("select")
def select(run_dir: str | Path, cfg: SelectConfig | None = None,
           engine: EngineConfig | Engine | None = None, *, force: bool = False) -> SelectResult:
    """Fit every abstraction in every segment over all demonstrations and choose one per
    segment; write RUN/selection/ (see sas_pipe.artifacts.selection).

    A selection made from the same tables and library (by content), with the same config and
    the same code (`code_digest`) is up to date: it is returned as it is and nothing is
    written (`force`: compute and write it again anyway).

    engine: where the batches run; an open Engine (its workers started and warmed already:
    `sas-pipe select` starts them before it imports this module) is used as it is, and left
    to its owner to close."""
    cfg = cfg or SelectConfig()
    engine = engine or EngineConfig(progress=False)
    run_dir = Path(run_dir)
    cfg = with_robot_library(cfg, run_dir)   # another robot's run: its library by default
    every = feature_tables(run_dir, cfg.features_dir)
    if cfg.segments == "auto":  # the segments found by `sas-pipe segment` (a one-line error if none)
        load_segments(run_dir)
    segments_file = run_dir / SEGMENTS_PATH if cfg.segments == "auto" else None
    inputs = input_digests(every, cfg, segments_file)   # before reading: what it is made from
    done = None if force else up_to_date(O.selection_dir(run_dir), inputs, cfg)
    # up to date only while every table is its log's: a log replaced since is named below
    # (with nothing to reuse, the logs are hashed once the workers are starting)
    stale = stale_tables(run_dir, every) if done is not None else None
    if done is not None and not stale:
        return done
    # One pool for every phase: its workers, forked from a server that imports numpy, polars
    # and scipy once (WORKER_PRELOAD), start now, while the tables are screened and the plan
    # is built. The code's digest (it parses every module select imports) is taken meanwhile,
    # by a worker (in a thread here, it held the interpreter's lock against the screening).
    with (contextlib.nullcontext(engine) if isinstance(engine, Engine)
          else Engine(engine, worker_memory_mb(cfg), preload=WORKER_PRELOAD)) as pool:
        pool.warm(TASK_MODULE)
        digest = None if _CODE_DIGEST else pool.submit(_digest_of, [Path(__file__)])
        batch = Batch("select")
        paths = screen_tables(run_dir, every, batch, cfg, stale)   # (stale None: found here)
        gone = left_out(paths, load_library(cfg.abstractions))
        dropped = gone.abstractions
        plan = build_plan(paths, cfg, exclude=list(dropped), left_out_columns=gone.columns)
        if segments_file is not None:
            plan = dataclasses.replace(plan, segments_file=segments_file)
        if cfg.segments == "phases":   # the phase level's skills (model/phases.py)
            plan = dataclasses.replace(plan, phases=phase_level(paths))
        out = O.selection_dir(run_dir)
        # Before the minutes of fitting: can the outputs be written at all?
        check_directory_target(out)
        remove_stale_temps(out.parent)
        red = reduce_demos(paths, plan, cfg, pool)
        if red.failed:
            # The batch policy: a table that cannot be used is left out, and the selection is
            # the one over the others, exactly (folds and sums as if it were not there), so
            # the map runs again without it.
            for name, cause in red.failed.items():
                batch.fail(name, cause)
            paths = [p for p in paths if p.name not in red.failed]
            if not paths:
                raise batch.error()
            if plan.phases is not None:   # the level of the tables it is fitted on
                plan = dataclasses.replace(plan, phases=phase_level(paths))
            red = reduce_demos(paths, plan, cfg, pool)
            if red.failed:
                name, cause = next(iter(red.failed.items()))
                raise SasPipeError(f"{cause} (it read on the first pass: changed during "
                                   "select?)")
        # The solves run here, in the driver: single-threaded BLAS like the engine's tasks, so
        # the numbers do not depend on the machine's core count (and a loaded machine is not
        # oversubscribed by BLAS threads spinning).
        with threadpool_limits(limits=1, user_api="blas"):
            result, trends = solve_and_trend(paths, plan, red, cfg, pool)
        selection, fits, chosen = result.selection, result.fits, result.chosen
        # no batch is left: the workers exit while the outputs are written
        if digest is not None and not _CODE_DIGEST:
            taken = digest.result()
            if not taken.ok:
                raise SasPipeError(taken.error)
            _CODE_DIGEST.append(taken.result)
        pool.release()
        criterion = effective_criterion(cfg, red.n_folds)
        summary = {"chosen": chosen, "verdicts": result.verdicts, "criterion": criterion, "criterion_asked": cfg.criterion,
                   "config": cfg.to_dict(),
                   "n_demos": red.n_demos, "heldout_folds": red.n_folds,
                   "files": [p.name for p in paths], "left_out": dict(batch.failures),
                   "left_out_abstractions": dropped,
                   "inputs": inputs, "code": code_digest()}
        if plan.phases is not None:
            summary["phase_level"] = plan.phases.to_json()
        # The fits, trends, summary and selection of one run belong together: selection/ is
        # replaced whole or not at all (a failed write used to leave new fits beside old choices).
        with atomic_directory(out) as tmp:
            O.fits_frame(fits).write_parquet(tmp / O.FITS_FILE)
            trends.write_parquet(tmp / O.TRENDS_FILE)
            write_json_atomic(tmp / O.SUMMARY_FILE, summary)
            result.curve.write_parquet(tmp / O.CURVE_FILE)
            selection.write_parquet(tmp / O.SELECTION_FILE)
        update_manifest(run_dir, "select", {"config": cfg.to_dict(), "n_demos": red.n_demos,
                                            "criterion": criterion, "chosen": chosen,
                                            "inputs": inputs, "code": code_digest(),
                                            "failed": dict(batch.failures)})
    return batch.finish(SelectResult(selection, chosen, out, criterion, red.n_demos,
                                     dict(batch.failures), left_out_abstractions=dropped))


def screen_tables(run_dir: Path, paths: list[Path], batch: Batch, cfg: SelectConfig,
                  stale: dict[str, str] | None = None) -> list[Path]:
    """The tables select fits on, each judged on its own before any fitting; the others are
    left out as failed items, one line each: a table that does not read; one out of date
    with its log (`stale_tables`); one with no rows (it would count as a fold with no
    samples); one made from the same log as an earlier one (one demonstration, not two); one
    whose columns or declared ranges disagree with the majority of the tables that bind the
    library (not with the first by name: one odd table sorted first used to leave every good
    table out). None left: the batch fails as a whole."""
    specs: dict[Path, TableSpec] = {}
    if stale is None:   # (select passes it when its up-to-date check found it first)
        stale = stale_tables(run_dir, paths)
    seen: dict[str, Path] = {}
    unlabelled: list[Path] = []
    for p in paths:
        try:
            spec = read_spec(p)
            if p.name in stale:
                raise InputFileError(p, stale[p.name].split(": ", 1)[1])
            if n_table_rows(p) == 0:
                raise InputFileError(p, "has no rows (a demonstration with no control "
                                     "steps); left out")
            if cfg.segments == "recorded":
                missing = unlabelled_rows(p)
                if missing:
                    unlabelled.append(p)
                    raise InputFileError(p, f"{missing} row(s) carry no recorded segment label "
                                         "(featurized from a log without the segment topic); "
                                         "--segments recorded needs them: "
                                         f"{no_labels_fix(run_dir)}")
        except InputFileError as exc:
            batch.fail(p.name, str(exc))
            continue
        origin = provenance(p).get("log_digest") or file_digest(p)
        if origin in seen:
            batch.fail(p.name, f"{p}: made from the same log as {seen[origin].name}: one "
                       "demonstration, counted once; left out")
            continue
        seen[origin] = p
        specs[p] = spec
    if not specs and unlabelled and len(unlabelled) == len(batch.failures):
        # every table lacks the labels (another robot's logs): one line for the run
        raise RunDirError(run_dir, f"none of the {len(unlabelled)} feature table(s) has "
                          "recorded segment labels (featurized from logs without the "
                          "segment topic), which --segments recorded fits on; nothing was "
                          "written", no_labels_fix(run_dir))
    if not specs:
        raise batch.error()
    library = load_library(cfg.abstractions)
    # the columns of programs some log could not feed: compared away, their abstractions left
    # out of every table (left_out_abstractions)
    gone = left_out(list(specs), library)
    specs = {p: without_columns(spec, gone.columns) for p, spec in specs.items()}
    library = library.without(gone.abstractions)
    counts: dict[TableSpec, list[Path]] = {}
    for p, spec in specs.items():
        counts.setdefault(spec, []).append(p)
    binding = []
    for spec in counts:
        try:
            library.resolve(spec.names)
            binding.append(spec)
        except SasPipeError:
            pass
    # None binds: the library's own error (exit 1) comes from the plan, as before.
    candidates = binding or list(counts)
    ref = max(candidates, key=lambda sp: (len(counts[sp]), -paths.index(counts[sp][0])))
    keep = []
    for p, spec in specs.items():
        diff = ref.difference(spec)
        if spec == ref:
            keep.append(p)
        else:
            batch.fail(p.name, f"{p}: schema disagrees with the other tables' "
                       f"({len(counts[ref])} of {len(specs)}, e.g. {counts[ref][0].name}: "
                       f"{diff or 'its columns do not bind the library'}); every feature "
                       "table of a run must have the same columns and declared ranges")
    return keep


def input_digests(tables: list[Path], cfg: SelectConfig,
                  segments_file: Path | None = None) -> dict:
    """The SHA-256 of every feature table considered and of the abstraction library (and, with
    --segments auto, of segments.parquet): report compares them with the run's files to tell a
    current selection from a stale one (evaluate and report the segments' too)."""
    out = {"tables": {p.name: file_digest(p) for p in tables},
           "library": file_digest(load_library(cfg.abstractions).path)}
    if segments_file is not None:
        out["segments"] = file_digest(segments_file)
    return out

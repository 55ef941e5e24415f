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
    n_table_rows,
    provenance,
    read_spec,
    stale_tables,
)
from sas_pipe.artifacts.segments import SEGMENTS_PATH, load_segments
from sas_pipe.batch import Batch
from sas_pipe.constants import SEGMENTS
from sas_pipe.digests import code_digest_of, file_digest
from sas_pipe.engine import Engine, EngineConfig, iter_tasks, run_tasks
from sas_pipe.errors import InputFileError, SasPipeError
from sas_pipe.fitting.demo import (
    AbstractionPlan,
    RunPlan,
    motor_activity,
)
from sas_pipe.fitting.mapreduce import (
    FitItem,
    Reduced,
    build_plan,
    fit_item,
    fit_task,
    reduce_demos,
)
from sas_pipe.fitting.trends import (
    TrendItem,
    TrendPart,
    bytes_per_abstraction,
    live_functions,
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
from sas_pipe.model.config import CRITERION_COLUMNS, SelectConfig
from sas_pipe.model.criteria import rank_scores
from sas_pipe.programs.library import load_library
from sas_pipe.runlock import locks_run


def ordered_segments(red: Reduced) -> list[tuple[str, int]]:
    """Segments to report: the data's, and the standard six when the data uses their names (a
    standard segment absent from every demonstration is reported as empty, not dropped)."""
    seen = sorted(red.segment_index.items(), key=lambda kv: (kv[1], kv[0]))
    names = {s for s, _ in seen}
    if names <= set(SEGMENTS):
        return [(s, red.segment_index.get(s, i)) for i, s in enumerate(SEGMENTS)]
    return seen


def _activity(red: Reduced, plan: RunPlan, segment: str, a: AbstractionPlan) -> float:
    return motor_activity(red.moments, segment, a.level_columns, plan.ref_spec.range_map)


def effective_criterion(cfg: SelectConfig, n_folds: int) -> str:
    """The criterion that selects: the configured one, except that with a single
    demonstration there is no held-out error and the paper's in-sample e_value decides."""
    return "paper" if cfg.criterion == "heldout" and n_folds < 2 else cfg.criterion


def summarise(red: Reduced, plan: RunPlan, cfg: SelectConfig,
              engine: EngineConfig | Engine | None = None
              ) -> tuple[pl.DataFrame, list[O.Fit], dict[str, str | None]]:
    rows: list[dict] = []
    fits: list[O.Fit] = []
    chosen: dict[str, str | None] = {}
    boot = (draws(red.n_folds, cfg.bootstrap_draws, cfg.bootstrap_seed)
            if red.n_folds > 1 and cfg.bootstrap_draws > 0 else None)
    jobs: list[FitItem] = []
    segments: list[tuple[str, list[dict], list[int | None]]] = []
    for segment, seg_index in ordered_segments(red):
        seg_rows, seg_jobs = [], []
        for a in plan.abstractions:
            key = (segment, a.name)
            p = a.basis.n_basis
            present = tuple(key in f for f in red.folds)
            n = sum(f[key].n for f in red.folds if key in f)
            n_demos = sum(f[key].n_demos for f in red.folds if key in f)
            sw = 0.0
            for f in red.folds:      # fold order, as the total's sum
                if key in f:
                    sw += f[key].sw
            row = {"segment": segment, "segment_index": seg_index, "abstraction": a.name,
                   "motor": a.motor, "basis": a.basis.kind, "n_basis": p,
                   "n_demos": n_demos, "n_samples": n, "weight_sum": sw}
            activity = _activity(red, plan, segment, a)
            eligible = n > 0 and activity > cfg.motor_active_frac
            flags = []
            if n == 0:
                flags.append("empty")
                row.update(e_value=math.nan, e_policy=math.nan, rss_value=math.nan,
                           bic=math.nan, heldout=math.nan, heldout_policy=math.nan,
                           policy_ridge=math.nan, policy_ridge_abs=0.0, edf_value=math.nan,
                           singular=False, rank_A=0, ridge_abs=0.0)
                seg_jobs.append(None)
            else:
                folds = tuple(f.get(key, a.zero_stats()) for f in red.folds)
                jobs.append(fit_item(folds, present, cfg,
                                    boot if boot is not None and eligible else None))
                seg_jobs.append(len(jobs) - 1)
            if n > 0 and not eligible:
                flags.append("inactive_motor")
            row.update(eligible=eligible, motor_activity=activity, flags=flags)
            seg_rows.append(row)
        segments.append((segment, seg_rows, seg_jobs))
    # One task per (segment, abstraction): the held-out folds, the fit and the bootstrap were
    # most of select's serial time (the bootstrap alone 17.5 of 44.7 s for 20 demonstrations,
    # cProfile, before it moved to the workers).
    done = [o for o in run_tasks(fit_task, jobs, engine or EngineConfig(progress=False),
                                 "select: solving")]
    for o in done:
        if not o.ok:
            raise SasPipeError(o.error)
    for segment, seg_rows, seg_jobs in segments:
        for a, r, j in zip(plan.abstractions, seg_rows, seg_jobs):
            if j is None:
                continue
            res = done[j].result
            r.update(res.row)
            if res.row["singular"]:
                r["flags"].insert(0, "singular")
            fits.append(O.Fit(segment, a.name, a.motor, a.basis.with_support(res.support),
                              a.motor_columns, res.w, res.w_pi,
                              None if a.policy_basis is None
                              else a.policy_basis.with_support(res.policy_support)))
        elig = np.array([r["eligible"] for r in seg_rows], dtype=bool)
        scores = [done[j].result.draws if j is not None else None for j in seg_jobs]
        rates = win_rates(scores, elig) if boot is not None else None
        for i, r in enumerate(seg_rows):
            for c in BOOT_CRITERIA:
                r[f"win_rate_{c}"] = float(rates[c][i]) if rates is not None else math.nan
        chosen[segment] = rank_segment(seg_rows, cfg, effective_criterion(cfg, red.n_folds))
        rows.extend(seg_rows)
    for r in rows:
        r["flags"] = ",".join(r["flags"])
    return selection_frame(rows), fits, chosen


def rank_segment(seg_rows: list[dict], cfg: SelectConfig, criterion: str) -> str | None:
    """Rank one segment's rows (dicts with `eligible`, the CRITERION_COLUMNS scores,
    `rss_value`, `win_rate_<criterion>`, a `flags` list) in place: rank_<criterion> for every
    criterion, then rank, selected, score, margin, margin_rel, near_tie by `criterion`.
    Returns the chosen abstraction (None when no row is eligible)."""
    eligible = np.array([r["eligible"] for r in seg_rows], dtype=bool)
    for crit, col in CRITERION_COLUMNS.items():
        ranks = rank_scores(np.array([r[col] for r in seg_rows], dtype=np.float64), eligible)
        for r, k in zip(seg_rows, ranks):
            r[f"rank_{crit}"] = int(k) if k else None
    col = CRITERION_COLUMNS[criterion]
    scores = np.array([r[col] for r in seg_rows], dtype=np.float64)
    ranks = np.array([r[f"rank_{criterion}"] or 0 for r in seg_rows])
    best_i = np.flatnonzero(ranks == 1)
    second = np.flatnonzero(ranks == 2)
    best = scores[best_i[0]] if len(best_i) else math.nan
    # The scale a margin is judged on: e_value carries the common offset -sum rho^. R^2, so
    # the paper's margins are measured against the error actually left (the best fit's
    # weighted residual); held-out errors are errors already; BIC differences are
    # log-likelihood units, judged absolutely (a difference under 2 is "not worth more than a
    # bare mention", Kass & Raftery 1995).
    if not len(best_i):
        reference = math.nan
    elif criterion == "paper":
        reference = abs(seg_rows[best_i[0]]["rss_value"])
    elif criterion == "heldout":
        reference = abs(best)
    else:
        reference = math.nan
    tie_limit = NEAR_TIE_BIC if criterion == "bic" else cfg.near_tie_rel * reference
    wins = np.array([r[f"win_rate_{criterion}"] for r in seg_rows], dtype=np.float64)
    by_wins = bool(np.isfinite(wins[eligible]).any()) if eligible.any() else False
    for i, r in enumerate(seg_rows):
        r["criterion"] = criterion
        r["score"] = float(scores[i])
        r["win_rate"] = float(wins[i])
        r["rank"] = int(ranks[i]) if ranks[i] else None
        r["selected"] = bool(ranks[i] == 1)
        if not len(best_i) or not ranks[i]:
            r["margin"], r["margin_rel"], r["near_tie"] = math.nan, math.nan, False
            continue
        if ranks[i] == 1:
            margin = float(scores[second[0]] - best) if len(second) else math.nan
        else:
            margin = float(scores[i] - best)
        r["margin"] = margin
        r["margin_rel"] = margin / reference if reference and np.isfinite(reference) else math.nan
        if by_wins:   # a rival that wins a fair share of the resamples
            r["near_tie"] = bool(ranks[i] != 1 and wins[i] >= cfg.near_tie_win_rate)
        else:
            r["near_tie"] = bool(np.isfinite(margin) and margin <= tie_limit)
    if by_wins and len(best_i):    # the chosen space is in a near-tie when a rival is
        seg_rows[best_i[0]]["near_tie"] = any(r["near_tie"] for r in seg_rows)
    for r in seg_rows:
        if r["near_tie"]:
            r["flags"].append("near_tie")
    return seg_rows[best_i[0]]["abstraction"] if len(best_i) else None


NEAR_TIE_BIC = 2.0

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
    "win_rate_heldout": pl.Float64, "margin": pl.Float64,
    "margin_rel": pl.Float64, "near_tie": pl.Boolean, "rank_paper": pl.Int64,
    "rank_bic": pl.Int64, "rank_heldout": pl.Int64, "singular": pl.Boolean,
    "rank_A": pl.Int64, "n_kept": pl.Int64, "ridge_abs": pl.Float64, "flags": pl.String,
}


def selection_frame(rows: list[dict]) -> pl.DataFrame:
    """selection.parquet's table from ranked rows (flags joined by commas)."""
    return pl.DataFrame([{k: r.get(k) for k in _SCHEMA} for r in rows], schema=_SCHEMA,
                        orient="row") if rows else pl.DataFrame(schema=_SCHEMA)


def _trend_results(items: list[TrendItem], engine: EngineConfig | Engine):
    """(item index, its parts' TrendResults) as the engine returns them."""
    for i, outcome in iter_tasks(trend_task, items, engine, "select: trends"):
        if not outcome.ok:
            raise SasPipeError(outcome.error)
        yield i, outcome.result


TRENDS_SCHEMA = {"segment": pl.String, "abstraction": pl.String, "step": pl.Int64,
                 "steps_to_end": pl.Int64, "error": pl.Float64, "n_samples": pl.Int64}


def compute_trends(paths: list[Path], plan: RunPlan, red: Reduced, cfg: SelectConfig,
                   engine: EngineConfig | Engine) -> pl.DataFrame:
    """The second pass: trend tasks over parts (a segment, a group of abstractions), packed
    into as many tasks as there are workers where the memory budget allows, so that each
    task reads every table once for all its parts."""
    parts: list[tuple[TrendPart, int, float]] = []     # (part, bytes, work)
    budget = cfg.trend_memory_mb * 2 ** 20
    for segment, _ in ordered_segments(red):
        t_max = red.t_max.get(segment, 0)
        if t_max == 0:
            continue
        group: list[int] = []
        lives: list[np.ndarray] = []
        used, work = 0, 0.0
        for i, a in enumerate(plan.abstractions):
            live = live_functions(red.folds, (segment, a.name), a.basis.n_basis)
            need = bytes_per_abstraction(t_max, len(live))
            if group and used + need > budget:
                parts.append((TrendPart(segment, tuple(group), t_max, tuple(lives)), used, work))
                group, lives, used, work = [], [], 0, 0.0
            group.append(i)
            lives.append(live)
            used += need
            work += t_max * len(live) ** 2 * (1.0 + len(live) / 48.0)  # the sums and solves
        if group:
            parts.append((TrendPart(segment, tuple(group), t_max, tuple(lives)), used, work))
    # Consecutive parts share a task up to the memory budget and an equal share of the work
    # per worker. The grouping changes no number: every abstraction has its own accumulator.
    workers = (engine if isinstance(engine, Engine) else Engine(engine)).workers  # the default
    share = sum(w for _, _, w in parts) / max(1, workers)
    items, cur, used, work = [], [], 0, 0.0
    for part, need, w in parts:
        if cur and (used + need > budget or work >= share):
            items.append(TrendItem(tuple(cur), tuple(paths), plan, cfg.ridge))
            cur, used, work = [], 0, 0.0
        cur.append(part)
        used += need
        work += w
    if cur:
        items.append(TrendItem(tuple(cur), tuple(paths), plan, cfg.ridge))
    frames: dict[tuple[str, str], pl.DataFrame] = {}
    for _, results in _trend_results(items, engine):
        for res in results:
            for name, err in res.errors.items():
                frames[(res.segment, name)] = pl.DataFrame({
                    "segment": [res.segment] * len(err), "abstraction": [name] * len(err),
                    "step": np.arange(len(err), dtype=np.int64),
                    "steps_to_end": np.arange(len(err) - 1, -1, -1, dtype=np.int64),
                    "error": err, "n_samples": res.n_samples})
    schema = TRENDS_SCHEMA
    if not frames:
        return pl.DataFrame(schema=schema)
    # segment order, then library order: as the parts were made
    order = [(p.segment, plan.abstractions[i].name) for p, _, _ in parts for i in p.abstractions]
    return pl.concat([frames[k] for k in order]).cast(schema)


@dataclass(frozen=True)
class SelectResult:
    selection: pl.DataFrame
    chosen: dict[str, str | None]
    out_dir: Path
    criterion: str = "heldout"     # the criterion that selected (see effective_criterion)
    n_demos: int = 0               # the demonstrations (tables) the selection is over
    left_out: dict[str, str] = field(default_factory=dict)   # tables that failed, and why
    up_to_date: bool = False       # nothing changed since the selection was made: not redone


# What one select worker holds at its peak, beyond a trend task's budget (cfg.trend_memory_mb,
# the largest of its tasks): the interpreter with numpy, polars and scipy imported (about
# 200 MB resident). The default number of workers is capped so that they fit in the memory
# the machine has available (sas_pipe.engine.default_workers).
WORKER_BASE_MB = 256.0


def worker_memory_mb(cfg: SelectConfig) -> float:
    return cfg.trend_memory_mb + WORKER_BASE_MB


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """Digest of the code a selection is computed by: this module and every sas_pipe module it
    imports, transitively (the fit, the statistics, the bases, the table readers). A selection
    made by other code is recomputed even when the version number did not change."""
    return code_digest_of([Path(__file__)], data_files=())


def _json(obj: object) -> object:
    """`obj` as it reads back from selection.json (tuples as lists, keys as strings)."""
    return json.loads(json.dumps(obj))


def up_to_date(out: Path, inputs: dict, cfg: SelectConfig) -> SelectResult | None:
    """The selection in `out`, if it was made from these inputs (the tables' and library's
    SHA-256), this config and this code, with no table left out (a left-out table is a failed
    item, reported again by recomputing); else None."""
    files = [out / name for name in (O.SUMMARY_FILE, O.SELECTION_FILE, O.FITS_FILE,
                                     O.TRENDS_FILE)]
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
                        {}, up_to_date=True)


@locks_run("select")
def select(run_dir: str | Path, cfg: SelectConfig | None = None,
           engine: EngineConfig | None = None, *, force: bool = False) -> SelectResult:
    """Fit every abstraction in every segment over all demonstrations and choose one per
    segment; write RUN/selection/ (see sas_pipe.artifacts.selection).

    A selection made from the same tables and library (by content), with the same config and
    the same code (`code_digest`) is up to date: it is returned as it is and nothing is
    written (`force`: compute and write it again anyway)."""
    cfg = cfg or SelectConfig()
    engine = engine or EngineConfig(progress=False)
    run_dir = Path(run_dir)
    every = feature_tables(run_dir, cfg.features_dir)
    if cfg.segments == "auto":  # the segments found by `sas-pipe segment` (a one-line error if none)
        load_segments(run_dir)
    segments_file = run_dir / SEGMENTS_PATH if cfg.segments == "auto" else None
    inputs = input_digests(every, cfg, segments_file)   # before reading: what it is made from
    done = None if force else up_to_date(O.selection_dir(run_dir), inputs, cfg)
    # up to date only while every table is its log's: a log replaced since is named below
    stale = stale_tables(run_dir, every)
    if done is not None and not stale:
        return done
    batch = Batch("select")
    paths = screen_tables(run_dir, every, batch, cfg, stale)
    plan = build_plan(paths, cfg)
    if segments_file is not None:
        plan = dataclasses.replace(plan, segments_file=segments_file)
    out = O.selection_dir(run_dir)
    # Before the minutes of fitting: can the outputs be written at all?
    check_directory_target(out)
    remove_stale_temps(out.parent)
    # One pool for both phases: the spawned workers import numpy, polars and scipy once.
    with Engine(engine, worker_memory_mb(cfg)) as pool:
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
            red = reduce_demos(paths, plan, cfg, pool)
            if red.failed:
                name, cause = next(iter(red.failed.items()))
                raise SasPipeError(f"{cause} (it read on the first pass: changed during "
                                   "select?)")
        # The solves run here, in the driver: single-threaded BLAS like the engine's tasks, so
        # the numbers do not depend on the machine's core count (and a loaded machine is not
        # oversubscribed by BLAS threads spinning).
        with threadpool_limits(limits=1, user_api="blas"):
            selection, fits, chosen = summarise(red, plan, cfg, pool)
        trends = compute_trends(paths, plan, red, cfg, pool) if cfg.trends else pl.DataFrame(
            schema=TRENDS_SCHEMA)
    criterion = effective_criterion(cfg, red.n_folds)
    summary = {"chosen": chosen, "criterion": criterion, "criterion_asked": cfg.criterion,
               "config": cfg.to_dict(),
               "n_demos": red.n_demos, "heldout_folds": red.n_folds,
               "files": [p.name for p in paths], "left_out": dict(batch.failures),
               "inputs": inputs, "code": code_digest()}
    # The fits, trends, summary and selection of one run belong together: selection/ is
    # replaced whole or not at all (a failed write used to leave new fits beside old choices).
    with atomic_directory(out) as tmp:
        O.fits_frame(fits).write_parquet(tmp / O.FITS_FILE)
        trends.write_parquet(tmp / O.TRENDS_FILE)
        write_json_atomic(tmp / O.SUMMARY_FILE, summary)
        selection.write_parquet(tmp / O.SELECTION_FILE)
    update_manifest(run_dir, "select", {"config": cfg.to_dict(), "n_demos": red.n_demos,
                                        "criterion": criterion, "chosen": chosen,
                                        "inputs": inputs, "code": code_digest(),
                                        "failed": dict(batch.failures)})
    return batch.finish(SelectResult(selection, chosen, out, criterion, red.n_demos,
                                     dict(batch.failures)))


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
    if stale is None:   # select has it already (its up-to-date check needs it first)
        stale = stale_tables(run_dir, paths)
    seen: dict[str, Path] = {}
    for p in paths:
        try:
            spec = read_spec(p)
            if p.name in stale:
                raise InputFileError(p, stale[p.name].split(": ", 1)[1])
            if n_table_rows(p) == 0:
                raise InputFileError(p, "has no rows (a demonstration with no control "
                                     "steps); left out")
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
    if not specs:
        raise batch.error()
    library = load_library(cfg.abstractions)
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

"""The evaluate stage: fitted policies run closed loop from held-out segment start states.

`evaluate(run_dir, cfg, engine, demos=, segments=)`:
1. the selection (RUN/selection) gives, per segment, the chosen abstraction, the runner-up and
   the worst eligible one, and their fits;
2. the start states come from held-out demonstrations: logs whose feature tables were not in
   the selection's input list. By default evaluate records `heldout_demos` new seeds into
   RUN/evaluate/logs (with the run's record config), unless they are there already;
3. one task per (demonstration, segment, compared abstraction) restores the segment's start
   state and runs the policy (`rollout.rollout`); results go to RUN/evaluate/evaluation.parquet.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe import __version__
from sas_pipe.abstractions.config import FeaturizeConfig
from sas_pipe.abstractions.table import read_topics
from sas_pipe.batch import Batch
from sas_pipe.constants import LOGS_DIR, MANIFEST_FILE, SEGMENTS
from sas_pipe.data_files import data_path
from sas_pipe.digests import cached_file_digest
from sas_pipe.engine import EngineConfig, run_tasks
from sas_pipe.errors import ConfigError, RunDirError
from sas_pipe.evaluate.actuate import column_ranges
from sas_pipe.evaluate.config import OTHER_ROLE, ROLES, SPACE_KEYWORDS, EvaluateConfig
from sas_pipe.evaluate.correlate import correlations, success_rates
from sas_pipe.evaluate.correlate import markdown as markdown_correlation
from sas_pipe.evaluate.demotrack import DemoTrack, read_track
from sas_pipe.evaluate.rollout import (
    RolloutResult,
    action_distance,
    path_distance,
    replay_rollout,
    rollout,
)
from sas_pipe.evaluate.startstate import DemoLog, read_demo_log
from sas_pipe.fsutil import (
    atomic_output,
    ensure_writable_dir,
    remove_stale_temps,
    update_manifest,
    write_json_atomic,
)
from sas_pipe.logs.sources import LogSource, logs_by_id
from sas_pipe.logs.sources import run_logs as find_run_logs
from sas_pipe.record.config import RecordConfig
from sas_pipe.record.stage import DemoTask, log_path, record_one
from sas_pipe.runlock import locks_run
from sas_pipe.segment.labels import check_selection_segments, load_segments, skill_of_recorded
from sas_pipe.select.outputs import Fit, fitted_tables, load_fits, load_selection, load_summary

EVALUATE_DIR = "evaluate"
EVALUATION_FILE = "evaluation.parquet"
CRITERIA_FILE = "criteria.parquet"      # per segment and criterion: Spearman vs success
PATHS_FILE = "paths.parquet"
PATH_KEY = "_path"
PATHS_SCHEMA = {
    "demo_id": pl.String, "segment": pl.String, "role": pl.String, "abstraction": pl.String,
    "step": pl.Int64, "base_x": pl.Float64, "base_y": pl.Float64, "base_z": pl.Float64,
    "wrist_x": pl.Float64, "wrist_y": pl.Float64, "wrist_z": pl.Float64,
}
ROLLOUTS_DIR = "rollouts"
PARTS_DIR = "parts"
REPLAY_ROLE = "replay"
REPLAY_NAME = "demonstration"   # the replay's "abstraction": the logged commands themselves
SHOWN_ROLES = (*ROLES, REPLAY_ROLE)
ROLE_ORDER = (*ROLES, OTHER_ROLE, REPLAY_ROLE)

SCHEMA = {
    "demo_id": pl.String, "seed": pl.Int64, "heldout": pl.Boolean, "segment": pl.String,
    "segment_index": pl.Int32, "role": pl.String, "abstraction": pl.String,
    "motor": pl.String, "rank": pl.Int64, "success": pl.Boolean, "steps": pl.Int64,
    "demo_steps": pl.Int64, "max_steps": pl.Int64, "step_ratio": pl.Float64,
    "goal_residual": pl.Float64, "action_dist": pl.Float64, "path_dist_base_m": pl.Float64,
    "path_dist_wrist_m": pl.Float64, "end_dist_base_m": pl.Float64,
    "end_dist_wrist_m": pl.Float64, "wall_s": pl.Float64, "rollout_log": pl.String,
}


class EvaluateError(ConfigError):
    """A demonstration or segment name that the run does not have."""

    def __init__(self, kind: str, name: str, known: Sequence[str]):
        self.kind, self.name = kind, name
        shown = ", ".join(list(known)[:8]) + (", ..." if len(known) > 8 else "")
        Exception.__init__(self, f"unknown {kind} {name!r}; known: {shown or 'none'}")


@dataclass(frozen=True)
class Task:
    """One rollout: a fit, run from one demonstration's start of one segment."""

    log: str
    heldout: bool
    segment: str
    role: str
    rank: int
    fit: Fit | None               # None: replay the demonstration's own commands
    horizon_factor: float
    save_log: str | None
    out_dir: str = ""
    topics: dict[str, str] | None = None   # featurize's topic config of the fit's tables


@functools.lru_cache(maxsize=4)
def load_start_log(log_path: str) -> tuple[DemoLog, DemoTrack]:
    """A log's start states and demonstrated track, cached per worker (tasks of one log run
    back to back)."""
    log = read_demo_log(log_path)
    n = max(s.last_step for s in log.spans.values()) + 1
    return log, read_track(log.path, log.record_config().control_rate_hz, n)


def task_key(task: Task) -> str:
    """What a rollout's result depends on: the code that runs it (`_code_digest`), the log's
    content (its SHA-256: a touched log keeps its rollouts, a log with other bytes of the same
    size does not), the segment, the fit (basis, policy basis and weights), the topics its
    programs read and the horizon. A stored result with another key is stale. The role is not part of it: the
    same fit run as "chosen" by one invocation and as one of "all" by another is the same
    rollout."""
    log = Path(task.log)
    h = hashlib.sha256()
    fit = task.fit
    for part in (__version__, _code_digest(), str(log.resolve()), cached_file_digest(log),
                 task.segment, task_name(task), None if fit is None else fit.basis.to_json(),
                 task.horizon_factor, task.save_log,
                 None if task.topics is None else sorted(task.topics.items())):
        h.update(repr(part).encode())
    # The policy's own basis: weights of one shape in two bases are two policies. Hashed only
    # when present: a fit without one is keyed by the same parts as before the option.
    if fit is not None and fit.policy_basis is not None:
        h.update(repr(("policy_basis", fit.policy_basis.to_json())).encode())
    if fit is not None:
        h.update(np.ascontiguousarray(fit.w_policy, np.float64).tobytes())
    return h.hexdigest()


# evaluate's modules that do not change what a rollout does or measures: the driver (this
# module, whose rollout code is hashed function by function below), options, the criterion
# correlation. Editing them keeps stored rollouts valid.
NOT_ROLLOUT_CODE = ("stage.py", "cli.py", "config.py", "correlate.py", "__init__.py")
# The models the simulator loads (record/robot.py and world.py read them by name).
MODEL_FILES = ("spangle.urdf", "door.urdf")


# What else a rollout runs (relative to sas_pipe/): the simulator, robot, sensors and message
# building of record (restore and observe are record's own), the abstraction programs, the log
# encoding and decoding, the fit's basis and reader, the constants. Their command-line modules
# and batch drivers (which no rollout runs; a re-recorded log changes its key by its mtime)
# are left out.
ROLLOUT_PACKAGES = ("record", "abstractions", "logs")
ROLLOUT_MODULES = ("constants.py", "select/basis.py", "select/outputs.py")
NOT_ROLLOUT_MODULES = ("record/stage.py", "abstractions/stage.py")


def rollout_sources() -> list[Path]:
    """The source files whose text a stored rollout's key covers (see _code_digest)."""
    root = Path(__file__).parent.parent
    files = [p for p in Path(__file__).parent.glob("*.py") if p.name not in NOT_ROLLOUT_CODE]
    for pkg in ROLLOUT_PACKAGES:
        files += [p for p in (root / pkg).rglob("*.py") if p.name != "cli.py"
                  and str(p.relative_to(root)) not in NOT_ROLLOUT_MODULES]
    files += [root / m for m in ROLLOUT_MODULES]
    return sorted(files)


@functools.lru_cache(maxsize=1)
def _code_digest() -> str:
    """Digest of the source that runs and measures a rollout (`rollout_sources`, and the
    simulator's model files): a stored rollout made by other code (another goal test, a change
    in how record restores or observes, a changed contact model) is stale even when the version
    number did not change. (It hashed only evaluate/*.py, so a change in record served stale
    rollouts.)"""
    h = hashlib.sha256()
    root = Path(__file__).parent.parent
    for path in rollout_sources():
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    for name in MODEL_FILES:
        h.update(data_path(name).read_bytes())
    for fn in (_run_one, _measured_row, _replay_row):
        h.update(inspect.getsource(fn).encode())
    return h.hexdigest()


def task_name(task: Task) -> str:
    return REPLAY_NAME if task.fit is None else task.fit.abstraction


def part_path(task: Task) -> Path:
    """Where one rollout's result is kept (RUN/evaluate/parts/<demo>/<segment>__<name>.json)."""
    log = Path(task.log)
    run_eval = Path(task.out_dir)
    return run_eval / PARTS_DIR / log.stem / f"{task.segment}__{task_name(task)}.json"


def run_one(task: Task) -> dict:
    """One rollout and its measurements (a top-level function: the engine's work item).

    The result is also stored atomically under RUN/evaluate/parts/ with its `task_key`, and a
    rerun returns a stored result with the same key instead of running again, so an
    interrupted evaluation resumes where it stopped."""
    part, key = part_path(task), task_key(task)
    if part.is_file():
        try:
            stored = json.loads(part.read_text())
        except (OSError, ValueError):
            stored = {}
        if stored.get("key") == key:
            return {**stored["row"], "heldout": task.heldout, "role": task.role,
                    "rank": None if task.fit is None else task.rank}
    row = _run_one(task)
    write_json_atomic(part, {"key": key, "row": row})
    return row


def _run_one(task: Task) -> dict:
    t0 = time.perf_counter()
    log, track = load_start_log(task.log)
    span = log.spans[task.segment]
    fit = task.fit
    if fit is None:
        return _replay_row(task, log, track, t0)
    res = rollout(log, track, task.segment, fit, horizon_factor=task.horizon_factor,
                  save_log=None if task.save_log is None else Path(task.save_log),
                  topics=task.topics)
    _, demo_u = track.actions(fit.motor, span.first_step, span.last_step, fit.motor_columns)
    lo, hi = column_ranges(fit.motor, fit.motor_columns)
    return _measured_row(task, log, track, res, t0, role=task.role,
                         abstraction=fit.abstraction, motor=fit.motor, rank=task.rank,
                         action_dist=action_distance(res.actions, demo_u, lo, hi))


def _measured_row(task: Task, log: DemoLog, track: DemoTrack, res: RolloutResult, t0: float,
                  **what: object) -> dict:
    """One row of evaluation.parquet: the rollout's start, `what` ran (role, abstraction,
    motor, rank, action_dist) and what it did, measured against the demonstration."""
    span = log.spans[task.segment]
    end = min(span.last_step + 1, track.n_steps - 1)   # the state the segment ended in
    return {
        "demo_id": log.demo_id, "seed": log.seed, "heldout": task.heldout,
        "segment": task.segment, "segment_index": SEGMENTS.index(task.segment), **what,
        "success": res.success, "steps": res.steps, "demo_steps": span.n_steps,
        "max_steps": res.max_steps, "step_ratio": res.steps / span.n_steps,
        "goal_residual": res.residual,
        "path_dist_base_m": path_distance(res.base_xyz[:, :2],
                                          track.base_xyz[span.first_step:end + 1, :2]),
        "path_dist_wrist_m": path_distance(res.wrist_xyz,
                                           track.wrist_xyz[span.first_step:end + 1]),
        "end_dist_base_m": float(np.linalg.norm(res.base_xyz[-1, :2] - track.base_xyz[end, :2])),
        "end_dist_wrist_m": float(np.linalg.norm(res.wrist_xyz[-1] - track.wrist_xyz[end])),
        "wall_s": time.perf_counter() - t0,
        "rollout_log": None if res.log_path is None else str(res.log_path),
        PATH_KEY: {"base": res.base_xyz.tolist(), "wrist": res.wrist_xyz.tolist()},
    }


def paths_frame(rows: list[dict]) -> pl.DataFrame:
    """paths.parquet: the executed base and wrist-marker positions (world, m) of every rollout,
    one row per state (step 0 = the segment's start state), for drawing beside the
    demonstration."""
    parts = []
    for r in rows:
        base = np.asarray(r[PATH_KEY]["base"], float).reshape(-1, 3)
        wrist = np.asarray(r[PATH_KEY]["wrist"], float).reshape(-1, 3)
        n = len(base)
        parts.append(pl.DataFrame({
            "demo_id": [r["demo_id"]] * n, "segment": [r["segment"]] * n,
            "role": [r["role"]] * n, "abstraction": [r["abstraction"]] * n,
            "step": np.arange(n, dtype=np.int64),
            "base_x": base[:, 0], "base_y": base[:, 1], "base_z": base[:, 2],
            "wrist_x": wrist[:, 0], "wrist_y": wrist[:, 1], "wrist_z": wrist[:, 2]},
            schema=PATHS_SCHEMA))
    return pl.concat(parts) if parts else pl.DataFrame(schema=PATHS_SCHEMA)


def _replay_row(task: Task, log: DemoLog, track: DemoTrack, t0: float) -> dict:
    res = replay_rollout(log, track, task.segment)
    return _measured_row(task, log, track, res, t0, role=REPLAY_ROLE, abstraction=REPLAY_NAME,
                         motor="all", rank=None, action_dist=float("nan"))


def compared(selection: pl.DataFrame, segment: str,
             spaces: Sequence[str] = ROLES) -> list[tuple[str, str, int]]:
    """(role, abstraction, rank) of the spaces of a segment to run, in rank order: by default
    the chosen, runner-up and worst eligible abstraction (fewer when fewer are eligible; each
    abstraction once). `spaces` (EvaluateConfig.spaces) may add "all" (every eligible space)
    or abstraction names; a space that is not chosen, runner-up or worst has role "other"."""
    rows = selection.filter((pl.col("segment") == segment) & pl.col("eligible")
                            & pl.col("rank").is_not_null()).sort("rank")
    if rows.height == 0:
        return []
    names = rows["abstraction"].to_list()
    roles = {names[0]: "chosen"}
    if rows.height > 1:
        roles.setdefault(names[1], "runner_up")
        roles.setdefault(names[-1], "worst")
    want = set()
    for s in spaces:
        if s == "all":
            want.update(names)
        elif s in ROLES:
            want.update(n for n, r in roles.items() if r == s)
        elif s in names:
            want.add(s)
    return [(roles.get(n, OTHER_ROLE), n, int(rows["rank"][i]))
            for i, n in enumerate(names) if n in want]


def fit_topics(run_dir: Path) -> dict[str, str]:
    """featurize's topic config (role -> topic) of the feature tables the selection was
    fitted on, as their provenance records it, so that a policy fitted on one camera's blobs
    runs on that camera. Spangle's default topics when no table records one; a one-line
    error when the tables disagree (no single program set could feed the fit)."""
    found: dict[str, dict[str, str]] = {}
    for path in fitted_tables(run_dir):
        topics = read_topics(path) if path.is_file() else None
        if topics is not None:
            found[path.name] = topics
    distinct = {json.dumps(t, sort_keys=True): name for name, t in found.items()}
    if len(distinct) > 1:
        a, b = list(distinct.values())[:2]
        diff = sorted(k for k in {*found[a], *found[b]}
                      if found[a].get(k) != found[b].get(k))
        raise RunDirError(run_dir, f"the selection's feature tables were featurized with "
                          f"different topics ({a} and {b} differ in {', '.join(diff)})",
                          "featurize them with one config and select again")
    return next(iter(found.values())) if found else dict(FeaturizeConfig().topics)


def check_spaces(selection: pl.DataFrame, spaces: Sequence[str]) -> None:
    """Every name in `spaces` is a keyword or one of the selection's abstractions."""
    known = selection["abstraction"].unique(maintain_order=True).to_list()
    for s in spaces:
        if s not in SPACE_KEYWORDS and s not in known:
            raise EvaluateError("space", s, [*SPACE_KEYWORDS, *known])


def _record_manifest(run_dir: Path) -> dict:
    """The record stage's entry of RUN/manifest.json ({} if there is none)."""
    manifest = run_dir / MANIFEST_FILE
    if not manifest.is_file():
        return {}
    try:
        return json.loads(manifest.read_text()).get("stages", {}).get("record", {})
    except (OSError, ValueError):
        return {}


def _run_seeds(run_dir: Path) -> list[int]:
    rec = _record_manifest(run_dir)
    if rec.get("seeds"):
        return [int(s) for s in rec["seeds"]]
    return [read_demo_log(p).seed for _, p in sorted(logs_by_id(run_dir / LOGS_DIR).items())]


def _record_config(run_dir: Path) -> RecordConfig:
    conf = _record_manifest(run_dir).get("config")
    return RecordConfig(**conf) if conf else RecordConfig()


def record_heldout(run_dir: Path, n: int, first_seed: int, engine: EngineConfig) -> list[Path]:
    """Make sure RUN/evaluate/logs holds n successful demonstrations with seeds >= first_seed
    (records missing ones with the run's record config, at most 2n seeds tried)."""
    eval_dir = run_dir / EVALUATE_DIR
    logs = ensure_writable_dir(eval_dir / LOGS_DIR)
    remove_stale_temps(logs)
    cfg = _record_config(run_dir)
    seed, tried = first_seed, 0
    have: list[Path] = []
    while len(have) < n and tried < 2 * n:
        want = n - len(have)
        tasks = [DemoTask(str(eval_dir), s, cfg) for s in range(seed, seed + want)]
        for task, out in zip(tasks, run_tasks(record_one, tasks, engine, "record held-out")):
            if out.ok and out.result.success:
                have.append(log_path(eval_dir, task.seed))
        seed += want
        tried += want
    return have


def start_logs(run_dir: Path, cfg: EvaluateConfig, engine: EngineConfig,
               demos: Sequence[str] | None, fit_ids: set[str],
               extra: Sequence[str | os.PathLike[str]] = ()) -> list[tuple[Path, bool]]:
    """(log, held out?) of the demonstrations whose start states are evaluated. The logs are
    found as featurize finds them (`sas_pipe.logs.sources`: .mcap files and rosbag2
    directories) in RUN/evaluate/logs, RUN/logs and the `extra` paths (--logs)."""
    eval_logs = logs_by_id(run_dir / EVALUATE_DIR / LOGS_DIR)
    try:
        run_logs = {src.demo_id: src.path for src in find_run_logs(run_dir, extra)}
    except RunDirError:   # no RUN/logs/ and no --logs: the held-out logs may still do
        run_logs = {}
    if demos:
        known = {**run_logs, **eval_logs}
        for name in demos:
            if name not in known:
                raise EvaluateError("demonstration", name, sorted(known))
        return [(known[name], name not in fit_ids) for name in demos]
    pool = {**{k: p for k, p in run_logs.items() if k not in fit_ids}, **eval_logs}
    if 0 < cfg.heldout_demos and len(pool) < cfg.heldout_demos:
        seeds = _run_seeds(run_dir) + [read_demo_log(p).seed for p in eval_logs.values()]
        first = cfg.heldout_seed if cfg.heldout_seed is not None else max(seeds, default=-1) + 1
        for p in record_heldout(run_dir, cfg.heldout_demos - len(pool), first, engine):
            pool[LogSource(p).demo_id] = p
    if not pool:
        raise RunDirError(run_dir, "no held-out demonstrations to start from",
                          "give --heldout N (N >= 1) or --demos NAME")
    chosen = sorted(pool.items())
    if cfg.heldout_demos:          # 0: every held-out log there is, none recorded
        chosen = chosen[:cfg.heldout_demos]
    return [(p, True) for _, p in chosen]


@dataclass
class EvaluateResult:
    table: pl.DataFrame
    path: Path
    failures: dict[str, str]
    correlation: pl.DataFrame | None = None    # correlate.correlations (criteria.parquet)

    def medians(self) -> dict[str, tuple[float, int]]:
        """segment -> (median successes over the evaluated spaces, how many spaces), where
        more than the chosen, runner-up and worst were evaluated (--spaces all)."""
        rates = success_rates(self.table)
        out = {}
        if not self.table.filter(pl.col("role") == OTHER_ROLE).height:
            return out
        for seg in dict.fromkeys(rates["segment"].to_list()):
            r = rates.filter(pl.col("segment") == seg)
            out[seg] = (float(r["successes"].median()), r.height)
        return out

    def success_table(self) -> pl.DataFrame:
        """Per segment and role: successes, rollouts, success rate, mean step ratio of the
        successful ones (held-out start states only when there are any)."""
        t = self.table
        if t.filter(pl.col("heldout")).height:
            t = t.filter(pl.col("heldout"))
        return (t.group_by("segment_index", "segment", "role", "abstraction")
                .agg(pl.col("success").sum().alias("successes"), pl.len().alias("rollouts"),
                     pl.col("success").mean().alias("rate"),
                     pl.col("step_ratio").filter(pl.col("success")).mean().alias("step_ratio"),
                     pl.col("action_dist").mean().alias("action_dist"),
                     pl.col("path_dist_base_m").mean().alias("path_dist_base_m"),
                     pl.col("path_dist_wrist_m").mean().alias("path_dist_wrist_m"))
                .with_columns(pl.col("role").replace_strict(
                    {r: i for i, r in enumerate(ROLE_ORDER)}, return_dtype=pl.Int32)
                    .alias("_r"))
                .sort("segment_index", "_r", "abstraction").drop("_r"))

    def markdown(self) -> str:
        """A summary.md section: success rate per segment, chosen vs runner-up vs worst."""
        st = self.success_table()
        held = self.table.filter(pl.col("heldout")).height > 0
        n_demos = self.table.filter(pl.col("heldout") == held)["demo_id"].n_unique()
        horizon = float((self.table["max_steps"] / self.table["demo_steps"]).max())
        intro = (f"Closed-loop rollouts from the segment start states of {n_demos} "
                 f"{'held-out' if held else 'in-fit'} demonstration(s) (`sas-pipe evaluate`); "
                 "success = the demonstrator's goal test within "
                 f"{horizon:.2g}x the demonstrated length.")
        med = self.medians()
        n_demo = self.table.filter(pl.col("heldout") == held)["demo_id"].n_unique()
        head = "| segment | chosen | runner-up | worst | "
        head += ("median eligible | demonstration replayed |" if med else
                 "demonstration replayed |")
        out = ["## Fitted policies in the simulator", "", intro, "", head,
               "| --- |" + " --- |" * (5 if med else 4)]
        for seg in dict.fromkeys(st["segment"].to_list()):
            rows = {r["role"]: r for r in st.filter(pl.col("segment") == seg).iter_rows(
                named=True)}
            cells = ["-" if (r := rows.get(role)) is None else
                     f"{r['abstraction']}: {r['successes']}/{r['rollouts']}"
                     for role in ROLES]
            if med:
                m = med.get(seg)
                cells.append("-" if m is None else f"{m[0]:g}/{n_demo} (of {m[1]} spaces)")
            r = rows.get(REPLAY_ROLE)
            cells.append("-" if r is None else f"{r['successes']}/{r['rollouts']}")
            out.append(f"| {seg} | " + " | ".join(cells) + " |")
        corr = markdown_correlation(self.correlation) if self.correlation is not None else []
        if corr:
            out += [""] + corr
        return "\n".join(out) + "\n"

    def lines(self) -> list[str]:
        """The printed table: one line per segment, chosen vs runner-up vs worst."""
        st = self.success_table()
        held = self.table.filter(pl.col("heldout")).height > 0
        kind = "held-out" if held else "in-fit"
        shown = self.table.filter(pl.col("heldout") == held)
        first = (f"evaluate: {shown.height} rollouts from {shown['demo_id'].n_unique()} "
                 f"{kind} demonstration(s) -> {self.path}")
        out = [first]
        head = f"{'segment':<11} " + " ".join(f"{r:<38}" for r in SHOWN_ROLES[:-1]) + \
            " replay"
        out.append(head.rstrip())
        for seg in dict.fromkeys(st["segment"].to_list()):
            rows = {r["role"]: r for r in st.filter(pl.col("segment") == seg).iter_rows(
                named=True)}
            cells = []
            for role in SHOWN_ROLES:
                r = rows.get(role)
                name = "" if role == REPLAY_ROLE or r is None else f"{r['abstraction']} "
                cells.append("-" if r is None else
                             f"{name}{r['successes']}/{r['rollouts']} "
                             f"({100 * r['rate']:.0f}%)")
            out.append(f"{seg:<11} " + " ".join(f"{c:<38}" for c in cells).rstrip())
        med = self.medians()
        if med:
            out.append("median successes over the evaluated eligible spaces: " + ", ".join(
                f"{seg} {m:g} of {k}" for seg, (m, k) in med.items()))
        if self.correlation is not None and self.correlation.height:
            out.append("Spearman(criterion ranking, success) per segment:")
            for seg in dict.fromkeys(self.correlation["segment"].to_list()):
                c = self.correlation.filter(pl.col("segment") == seg)
                out.append(f"  {seg:<11} " + "  ".join(
                    f"{r['criterion']} {r['spearman']:+.2f}" if math.isfinite(r["spearman"])
                    else f"{r['criterion']} n/a" for r in c.iter_rows(named=True)))
        if self.failures:
            out.append(f"{len(self.failures)} rollout(s) failed to run (one line each on "
                       "stderr); the others are in evaluation.parquet")
        return out


def load_evaluation(run_dir: str | Path) -> EvaluateResult:
    """RUN/evaluate/evaluation.parquet as an EvaluateResult (for report and users)."""
    path = Path(run_dir) / EVALUATE_DIR / EVALUATION_FILE
    if not path.is_file():
        raise RunDirError(run_dir, f"no {EVALUATE_DIR}/{EVALUATION_FILE}",
                          "run `sas-pipe evaluate RUN_DIR` first")
    corr = path.parent / CRITERIA_FILE
    return EvaluateResult(pl.read_parquet(path), path, {},
                          pl.read_parquet(corr) if corr.is_file() else None)


def summary_section(run_dir: str | Path) -> str:
    """The markdown section report appends to summary.md: "" if the run was not evaluated."""
    if not (Path(run_dir) / EVALUATE_DIR / EVALUATION_FILE).is_file():
        return ""
    return "\n" + load_evaluation(run_dir).markdown()


def checked_run(run_dir: str | Path, segments: Sequence[str] | None) -> Path:
    """The run directory, after checking it is one and that every asked segment exists (one
    line otherwise): what evaluate and refine check before reading anything."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunDirError(run_dir, "is not a directory", "give a run directory")
    for name in segments or ():
        if name not in SEGMENTS:
            raise EvaluateError("segment", name, SEGMENTS)
    return run_dir


@locks_run("evaluate")
def evaluate(run_dir: str | Path, cfg: EvaluateConfig | None = None,
             engine: EngineConfig | None = None, *, demos: Sequence[str] | None = None,
             segments: Sequence[str] | None = None,
             logs: Sequence[str | os.PathLike[str]] = ()) -> EvaluateResult:
    """Run the compared fits of every segment from the start states of held-out
    demonstrations; write RUN/evaluate/evaluation.parquet (atomically). `logs`: more logs
    besides RUN/logs/ (as featurize's --logs)."""
    cfg = cfg or EvaluateConfig()
    engine = engine or EngineConfig(progress=False)
    run_dir = checked_run(run_dir, segments)
    selection = load_selection(run_dir)   # one-line error if there is no selection
    check_spaces(selection, cfg.spaces)
    check_selection_segments(run_dir, cfg.segments, load_summary(run_dir))
    fits = load_fits(run_dir)
    fit_ids = {p.stem for p in fitted_tables(run_dir)}
    # The selection's rows are named by the segments it was made on; with "auto" those are the
    # detected skills, judged on the recorded segment (start state, goal test) each covers most.
    skill_of = (skill_of_recorded(fitted_tables(run_dir), load_segments(run_dir))
                if cfg.segments == "auto" else {s: s for s in SEGMENTS})
    topics = fit_topics(run_dir)
    logs = start_logs(run_dir, cfg, engine, demos, fit_ids, logs)
    out_dir = ensure_writable_dir(run_dir / EVALUATE_DIR)
    remove_stale_temps(out_dir)
    tasks: list[Task] = []
    for seg in segments or SEGMENTS:
        if cfg.replay:
            for log, heldout in logs:
                tasks.append(Task(str(log), heldout, seg, REPLAY_ROLE, 0, None,
                                  cfg.horizon_factor, None, str(out_dir), topics))
        skill = skill_of.get(seg)
        for role, name, rank in compared(selection, skill, cfg.spaces) if skill else []:
            for log, heldout in logs:
                save = (str(out_dir / ROLLOUTS_DIR / LogSource(log).demo_id
                            / f"{seg}__{name}.mcap")
                        if cfg.save_rollouts else None)
                tasks.append(Task(str(log), heldout, seg, role, rank, fits[(skill, name)],
                                  cfg.horizon_factor, save, str(out_dir), topics))
    # one log's tasks back to back, so each worker's log cache (load_start_log) hits
    tasks.sort(key=lambda t: t.log)
    if not tasks:
        raise RunDirError(run_dir, "the selection has no eligible abstraction in the chosen "
                          "segment(s)", "check RUN/selection/selection.parquet")
    rows, batch = [], Batch("evaluate")
    for task, out in zip(tasks, run_tasks(run_one, tasks, engine, "evaluate")):
        row = batch.result(f"{LogSource(Path(task.log)).demo_id}/{task.segment}/"
                           f"{task_name(task)}", out)
        if row is not None:
            rows.append(row)
    failures = batch.failures
    if not rows:
        raise batch.error()   # nothing ran: nothing is written
    with atomic_output(out_dir / PATHS_FILE) as tmp:
        paths_frame(rows).write_parquet(tmp)
    table = pl.DataFrame([{k: v for k, v in r.items() if k != PATH_KEY} for r in rows],
                         schema=SCHEMA)
    corr = correlations(table, selection)
    with atomic_output(out_dir / CRITERIA_FILE) as tmp:
        corr.write_parquet(tmp)
    path = out_dir / EVALUATION_FILE
    with atomic_output(path) as tmp:   # last: its presence marks a complete evaluation
        table.write_parquet(tmp)
    result = EvaluateResult(table, path, failures, corr)
    st = result.success_table()
    update_manifest(run_dir, "evaluate", {
        "version": __version__, "config": cfg.to_dict(),
        "demos": [LogSource(p).demo_id for p, _ in logs], "segments": list(segments or SEGMENTS),
        "spaces": list(cfg.spaces),
        "skills": {s: skill_of.get(s) for s in segments or SEGMENTS},
        "success": {f"{r['segment']}/{r['role']}": [r["successes"], r["rollouts"]]
                    for r in st.iter_rows(named=True)},
        "failed": failures})
    return batch.finish(result)

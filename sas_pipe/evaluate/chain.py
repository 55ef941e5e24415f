"""`evaluate --chain`: the whole task (or consecutive skills of it) run from the chosen spaces'
fitted policies, one episode per held-out demonstration (`closedloop/chain.py`), written to
RUN/evaluate/chain.parquet; each episode's rows are stored with a key over what they depend
on, so a rerun reuses them."""

from __future__ import annotations

import functools
import hashlib
import itertools
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe import __version__
from sas_pipe.artifacts.chain import (
    CHAIN_SCHEMA,
    CHAIN_SEGMENT,
    ChainResult,
    chain_path,
    chain_paths_path,
    skill_rates,
    write_chain,
)
from sas_pipe.artifacts.evaluation import (
    EVALUATE_DIR,
    EVALUATION_FILE,
    PATH_KEY,
    REPLAY_NAME,
    REPLAY_ROLE,
    paths_frame,
)
from sas_pipe.artifacts.goaltests import SWITCHES_FILE
from sas_pipe.artifacts.segments import check_selection_segments, load_segments, skill_of_recorded
from sas_pipe.artifacts.selection import (
    Fit,
    checked_run,
    compared,
    fitted_tables,
    load_fits,
    load_phase_level,
    load_selection,
    load_summary,
)
from sas_pipe.batch import Batch
from sas_pipe.closedloop.chain import chain_order, consecutive, phase_level_of, run_chain
from sas_pipe.closedloop.goaltests import GoalSpec
from sas_pipe.closedloop.heldout import run_robot, start_logs
from sas_pipe.closedloop.termination import InitiationClassifier, fit_classifier
from sas_pipe.digests import cached_file_digest, code_digest_of
from sas_pipe.engine import EngineConfig, run_tasks
from sas_pipe.errors import ConfigError, RunDirError
from sas_pipe.evaluate.config import EvaluateConfig
from sas_pipe.evaluate.goaltests import goal_specs
from sas_pipe.evaluate.stage import fit_topics
from sas_pipe.evaluate.tasks import PARTS_DIR, load_start_log, stored_part
from sas_pipe.fsutil import (
    atomic_output,
    ensure_writable_dir,
    remove_stale_temps,
    update_manifest,
    write_json_atomic,
)
from sas_pipe.logs.sources import LogSource
from sas_pipe.model.phases import PhaseLevel
from sas_pipe.runlock import locks_run


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """Digest of the code an episode runs: this module's import closure (the chain, the
    rollout's parts, the robot, the programs) and the simulator's model files."""
    return code_digest_of([Path(__file__)])


@dataclass(frozen=True)
class ChainTask:
    """One episode: the skills' (segment, fit) in order, from one demonstration's start."""

    log: str
    heldout: bool
    skills: tuple[tuple[str, Fit], ...]
    horizon_factor: float
    out_dir: str
    topics: dict[str, str] | None = None
    goals: tuple[tuple[str, GoalSpec], ...] = ()   # derived goal tests (none: the robot's)
    switches: tuple[InitiationClassifier | None, ...] | None = None   # the learned switch
    level: PhaseLevel | None = None   # --segments phases: the selection's phase level
    on_horizon: str = "fail"   # --on-horizon: a skill's horizon fails the episode, or hands on
    # the steps each skill's horizon is a multiple of (None: this log's; --on-horizon next:
    # the training demonstrations' median, `training_lengths`)
    lengths: tuple[tuple[str, int], ...] | None = None


def task_key(task: ChainTask) -> str:
    """The code, the log's content, every skill's segment and fit (basis, policy basis,
    weights), the horizon and the topics: a stored episode with another key is stale."""
    log = Path(task.log)
    h = hashlib.sha256()
    for part in (__version__, code_digest(), str(log.resolve()), cached_file_digest(log),
                 task.horizon_factor,
                 None if task.topics is None else sorted(task.topics.items())):
        h.update(repr(part).encode())
    for segment, fit in task.skills:
        h.update(repr((segment, fit.abstraction, fit.motor, fit.motor_columns,
                       fit.basis.to_json(),
                       None if fit.policy_basis is None else fit.policy_basis.to_json()))
                 .encode())
        h.update(np.ascontiguousarray(fit.w_policy, np.float64).tobytes())
    for segment, spec in task.goals:
        h.update(repr(("goal", segment, spec.digest_part())).encode())
    if task.level is not None:
        h.update(repr(("level", task.level.to_json())).encode())
    if task.switches is not None:
        h.update(repr(("switches", [None if c is None else c.to_dict()
                                    for c in task.switches])).encode())
    if task.on_horizon != "fail":   # hashed only when not the default: the default keeps keys
        h.update(repr(("on_horizon", task.on_horizon)).encode())
    if task.lengths is not None:
        h.update(repr(("lengths", task.lengths)).encode())
    return h.hexdigest()


def part_path(task: ChainTask) -> Path:
    """RUN/evaluate/parts/<demo>/chain__<first>-<last>.json."""
    first, last = task.skills[0][0], task.skills[-1][0]
    how = ("" if task.switches is None else "__learned") + (
        "" if task.on_horizon == "fail" else f"__{task.on_horizon}")
    return (Path(task.out_dir) / PARTS_DIR / Path(task.log).stem
            / f"chain__{first}-{last}{how}.json")


def run_episode(task: ChainTask) -> list[dict]:
    """One chained episode's rows (a top-level function: the engine's work item), stored
    atomically with its key; a stored result with the same key is returned instead."""
    part, key = part_path(task), task_key(task)
    stored = stored_part(part, key)
    if stored is not None:
        return [{**r, "heldout": task.heldout, PATH_KEY: stored.get("paths")}
                for r in stored["rows"]]
    t0 = time.perf_counter()
    log, track = load_start_log(task.log)
    level = phase_level_of(log.robot, [s for s, _ in task.skills], task.level)
    order = chain_order(log.robot, [s for s, _ in task.skills], level)
    points: list = []
    outcomes = run_chain(log, track, task.skills, horizon_factor=task.horizon_factor,
                         topics=task.topics, goals=dict(task.goals), switches=task.switches,
                         points=points, level=level, on_horizon=task.on_horizon,
                         lengths=None if task.lengths is None else dict(task.lengths))
    # the task's success: every skill reached its goal; handing on at a horizon, the task's
    # own goal (the last skill's test) judges it
    done = (all(o.reached for o in outcomes) if task.on_horizon == "fail"
            else outcomes[-1].reached)
    wall = time.perf_counter() - t0
    rows = [{"demo_id": log.demo_id, "seed": log.seed, "heldout": task.heldout,
             "skill_index": (order.index(o.segment) if level is None
                             else level.index(o.segment)), "skill": o.segment,
             "space": o.abstraction, "start_step": o.start_step, "end_step": o.end_step,
             "max_steps": o.max_steps, "reached": o.reached, "end_reason": o.end_reason,
             "goal_residual": o.residual, "off_support_frac": o.off_support_frac,
             "task_success": done, "wall_s": wall} for o in outcomes]
    # the demonstration over the same skills: its logged states from the first one's start to
    # the state the last one ended in
    spans = [log.spans[s if level is None else level.segment(s)] for s, _ in task.skills]
    a, b = spans[0].first_step, min(spans[-1].last_step + 1, track.n_steps - 1)
    paths = {"chained": {"base": [[float(v) for v in p[0]] for p in points],
                         "wrist": [[float(v) for v in p[1]] for p in points]},
             "demonstration": {"base": track.base_xyz[a:b + 1].tolist(),
                               "wrist": track.wrist_xyz[a:b + 1].tolist()}}
    write_json_atomic(part, {"key": key, "rows": rows, "paths": paths})
    return [{**r, PATH_KEY: paths} for r in rows]


def chain_skills(run_dir: Path, cfg: EvaluateConfig, segments: Sequence[str] | None,
                 level: PhaseLevel | None = None) -> tuple[tuple[str, Fit], ...]:
    """(segment, the chosen space's fit) of every chained segment (or skill of the phase
    level, on a selection made with --segments phases: `level`), in the task's order; a
    one-line error when the segments are not consecutive or one has no chosen space."""
    robot = run_robot(run_dir)
    skills = level.names if level is not None else robot.skills
    segments = list(segments or skills)
    if not consecutive(segments, skills):
        raise ConfigError("segments", ",".join(segments), "consecutive segments in the task's "
                          f"order ({', '.join(skills)}), none skipped")
    selection = load_selection(run_dir)
    check_selection_segments(run_dir, cfg.segments, load_summary(run_dir))
    fits = load_fits(run_dir)
    skill_of = (skill_of_recorded(fitted_tables(run_dir), load_segments(run_dir))
                if cfg.segments == "auto" else {s: s for s in skills})
    out = []
    for seg in segments:
        skill = skill_of.get(seg)
        picked = compared(selection, skill, ("chosen",)) if skill else []
        if not picked:
            raise RunDirError(run_dir, f"the selection has no chosen space for segment "
                              f"{seg!r}, so the chain cannot run it",
                              "check RUN/selection/selection.parquet, or chain other segments")
        out.append((seg, fits[(skill, picked[0][1])]))
    return tuple(out)


@locks_run("evaluate")
def evaluate_chain(run_dir: str | Path, cfg: EvaluateConfig | None = None,
                   engine: EngineConfig | None = None, *, demos: Sequence[str] | None = None,
                   segments: Sequence[str] | None = None,
                   logs: Sequence[str | os.PathLike[str]] = ()) -> ChainResult:
    """Run the chosen spaces' policies of `segments` (default all six) one after another from
    the first one's start state in every held-out demonstration (cfg's --heldout,
    --heldout-seed, --horizon; --spaces and --replay do not apply); write
    RUN/evaluate/chain.parquet (atomically)."""
    cfg = cfg or EvaluateConfig()
    engine = engine or EngineConfig(progress=False)
    robot = run_robot(run_dir)
    if segments and all("." in s for s in segments):   # "segment.phase...": that level
        cfg = cfg.replace(segments="phases")
    level = load_phase_level(run_dir) if cfg.segments == "phases" else None
    run_dir = checked_run(run_dir, segments, robot.skills if level is None else level.names)
    skills = chain_skills(run_dir, cfg, segments, level)
    topics = fit_topics(run_dir)
    fit_ids = {p.stem for p in fitted_tables(run_dir)}
    starts = start_logs(run_dir, cfg.heldout_demos, cfg.heldout_seed, engine, demos, fit_ids,
                        logs)
    out_dir = ensure_writable_dir(run_dir / EVALUATE_DIR)
    remove_stale_temps(out_dir)
    specs = goal_specs(run_dir, cfg.goal_test, cfg.goal_quantile, engine, logs) or {}
    if level is not None:   # a segment's derived test ends the skill of its last phase
        last = {level.segment(n): n for n in level.names}
        specs = {last[s]: spec for s, spec in specs.items() if s in last}
    goals = tuple((s, specs[s]) for s, _ in skills if s in specs)
    switches = (learned_switches(run_dir, skills, out_dir, level,
                                 cfg.switch_features == "both")
                if cfg.termination == "learned" else None)
    # a hand-over at the horizon is the executive's decision: its horizons come from the
    # training demonstrations, not from how long the demonstrator took from this start
    lengths = (training_lengths(run_dir, [s for s, _ in skills], level)
               if cfg.on_horizon == "next" else None)
    tasks = [ChainTask(str(log), heldout, skills, cfg.horizon_factor, str(out_dir), topics,
                       goals, switches, level, cfg.on_horizon, lengths)
             for log, heldout in starts]
    rows, batch = [], Batch("evaluate --chain")
    for task, out in zip(tasks, run_tasks(run_episode, tasks, engine, "evaluate --chain")):
        got = batch.result(f"{LogSource(Path(task.log)).demo_id}/chain", out)
        if got is not None:
            rows.extend(got)
    if not rows:
        raise batch.error()   # nothing ran: nothing is written
    with atomic_output(chain_paths_path(run_dir)) as tmp:
        chain_paths(rows).write_parquet(tmp)
    table = pl.DataFrame([{k: v for k, v in r.items() if k != PATH_KEY} for r in rows],
                         schema=CHAIN_SCHEMA)
    path = chain_path(run_dir)
    write_chain(table, path)
    names = [s for s, _ in skills]
    evaluation = out_dir / EVALUATION_FILE
    rates = (skill_rates(pl.read_parquet(evaluation),
                         table["demo_id"].unique(maintain_order=True).to_list(), names,
                         {s: f.abstraction for s, f in skills})
             if evaluation.is_file() else None)
    result = ChainResult(table, path, rates, batch.failures)
    episodes = table.group_by("demo_id").agg(pl.col("task_success").first())
    update_manifest(run_dir, "evaluate_chain", {
        "version": __version__, "config": cfg.to_dict(),
        "demos": [LogSource(p).demo_id for p, _ in starts], "segments": names,
        "spaces": {s: f.abstraction for s, f in skills},
        "task_success": [int(episodes["task_success"].sum()), episodes.height],
        "bound": result.bound, "failed": batch.failures})
    return batch.finish(result)


def training_lengths(run_dir: Path, names: Sequence[str], level: PhaseLevel | None
                     ) -> tuple[tuple[str, int], ...]:
    """Per skill, the median over the training feature tables of its steps in each (all its
    visits; tables without it left out), rounded up: the steps `--on-horizon next`'s horizons
    are a multiple of. A recorded segment's steps are its rows; a phase-level skill's, its
    phases' rows. A skill no table has is a one-line error."""
    counts: dict[str, list[int]] = {n: [] for n in names}
    label = "segment" if level is None else "phase"
    for p in fitted_tables(run_dir):
        per = dict(pl.read_parquet(p, columns=[label]).group_by(label).len().iter_rows())
        for n in names:
            k = (level.steps(n, per) if level is not None else int(per.get(n, 0)))
            if k > 0:
                counts[n].append(k)
    missing = [n for n, c in counts.items() if not c]
    if missing:
        raise RunDirError(run_dir, f"no training table has {', '.join(missing)}: no horizon "
                          "to hand on at (--on-horizon next)")
    return tuple((n, int(np.ceil(np.median(c)))) for n, c in counts.items())


def chain_paths(rows: Sequence[dict]) -> pl.DataFrame:
    """chain_paths.parquet (artifacts/chain.py): per episode the chained path (role chosen)
    and the demonstration's (role replay), from each episode's first row."""
    out, seen = [], set()
    for r in rows:
        if r["demo_id"] in seen or not r.get(PATH_KEY):
            continue
        seen.add(r["demo_id"])
        for role, name, which in ((REPLAY_ROLE, REPLAY_NAME, "demonstration"),
                                  ("chosen", "chained policies", "chained")):
            out.append({"demo_id": r["demo_id"], "segment": CHAIN_SEGMENT, "role": role,
                        "abstraction": name, PATH_KEY: r[PATH_KEY][which]})
    return paths_frame(out)


def learned_switches(run_dir: Path, skills: Sequence[tuple[str, Fit]], out_dir: Path,
                     level: PhaseLevel | None = None, both: bool = False
                     ) -> tuple[InitiationClassifier | None, ...]:
    """Per chained skill but the last, the initiation classifier of the next one, fitted on
    the training feature tables (closedloop/termination.py) over the next skill's chosen
    space's features (`both`: and the current skill's), and written to
    RUN/evaluate/switches.json; None for the last (its goal test ends it)."""
    columns = sorted({c for _, f in skills for c in f.state_columns})
    # the phase level: the tables' phase labels, as the skills they are part of
    tables = [pl.read_parquet(p, columns=["phase", "step", *columns]).with_columns(
                  segment=pl.col("phase").replace_strict(
                      {ph: n for n, members, _ in level.skills for ph in members},
                      default=None, return_dtype=pl.String)).drop("phase")
              if level is not None else pl.read_parquet(p, columns=["segment", "step", *columns])
              for p in fitted_tables(run_dir)]
    out: list[InitiationClassifier | None] = []
    for (after, before), (skill, fit) in itertools.pairwise(skills):
        cols = (list(dict.fromkeys([*before.state_columns, *fit.state_columns])) if both
                else list(fit.state_columns))
        try:
            out.append(fit_classifier(tables, after, skill, cols))
        except ValueError as exc:
            raise RunDirError(run_dir, str(exc), "chain with --termination goal") from None
    out.append(None)
    write_json_atomic(out_dir / SWITCHES_FILE,
                      {"version": __version__, "switches": [c.to_dict() for c in out if c]})
    return tuple(out)

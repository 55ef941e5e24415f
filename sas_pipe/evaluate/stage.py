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

import json
import os
from collections.abc import Sequence
from pathlib import Path

import polars as pl

from sas_pipe import __version__
from sas_pipe.artifacts.correlation import correlations
from sas_pipe.artifacts.evaluation import (
    CRITERIA_FILE,
    EVALUATE_DIR,
    EVALUATION_FILE,
    PATH_KEY,
    PATHS_FILE,
    REPLAY_ROLE,
    SCHEMA,
    EvaluateResult,
    paths_frame,
)
from sas_pipe.artifacts.feature_table import read_topics
from sas_pipe.artifacts.segments import check_selection_segments, load_segments, skill_of_recorded
from sas_pipe.artifacts.selection import (
    checked_run,
    compared,
    fitted_tables,
    load_fits,
    load_phase_level,
    load_selection,
    load_summary,
)
from sas_pipe.batch import Batch
from sas_pipe.closedloop.handoff import next_segment
from sas_pipe.closedloop.heldout import run_robot, start_logs
from sas_pipe.engine import EngineConfig, run_tasks
from sas_pipe.errors import ConfigError, RunDirError, UnknownNameError
from sas_pipe.evaluate.config import SPACE_KEYWORDS, EvaluateConfig
from sas_pipe.evaluate.goaltests import goal_specs
from sas_pipe.evaluate.handoff import CONTROL_NAME, ControlTask, run_control
from sas_pipe.evaluate.tasks import ROLLOUTS_DIR, Task, run_one, task_name
from sas_pipe.fsutil import atomic_output, ensure_writable_dir, remove_stale_temps, update_manifest
from sas_pipe.logs.sources import LogSource
from sas_pipe.runlock import locks_run

# the name evaluate's unknown-name error had first (UnknownNameError)
EvaluateError = UnknownNameError


def fit_topics(run_dir: Path) -> dict[str, str]:
    """featurize's topic config (role -> topic) of the feature tables the selection was
    fitted on, as their provenance records it, so that a policy fitted on one camera's blobs
    runs on that camera. The run's robot's default topics when no table records one; a one-line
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
    return next(iter(found.values())) if found else dict(run_robot(run_dir).topics)


def check_spaces(selection: pl.DataFrame, spaces: Sequence[str]) -> None:
    """Every name in `spaces` is a keyword or one of the selection's abstractions."""
    known = selection["abstraction"].unique(maintain_order=True).to_list()
    for s in spaces:
        if s not in SPACE_KEYWORDS and s not in known:
            raise UnknownNameError("space", s, [*SPACE_KEYWORDS, *known])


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
    phases = cfg.segments == "phases"
    if phases and cfg.handoff:
        raise ConfigError("handoff", True, "off with --segments phases (the handoff test runs "
                          "the next recorded segment's controller; not built for the phases)")
    if phases and cfg.goal_test != "demonstrator":
        raise ConfigError("goal_test", cfg.goal_test, "demonstrator with --segments phases "
                          "(a skill of the phase level ends where the demonstrator ends its "
                          "last phase; derived tests are the recorded segments')")
    skills = run_robot(run_dir).skills   # the run's robot's skills, in order
    run_dir = checked_run(run_dir, None if phases else segments, skills)
    selection = load_selection(run_dir)   # one-line error if there is no selection
    check_spaces(selection, cfg.spaces)
    summary = load_summary(run_dir)
    check_selection_segments(run_dir, cfg.segments, summary)
    level = load_phase_level(run_dir, summary) if phases else None
    if level is not None:   # the skills are the phase level's; a rollout of one starts at
        skills = level.names  # its first step in the log (closedloop/phases.skill_start)
        for name in segments or ():
            if name not in skills:
                raise UnknownNameError("skill", name, skills)
    fits = load_fits(run_dir)
    fit_ids = {p.stem for p in fitted_tables(run_dir)}
    # The selection's rows are named by the segments it was made on; with "auto" those are the
    # detected skills, judged on the recorded segment (start state, goal test) each covers most.
    skill_of = (skill_of_recorded(fitted_tables(run_dir), load_segments(run_dir))
                if cfg.segments == "auto" else {s: s for s in skills})

    def phase_fields(seg: str) -> dict:   # a skill of the phase level: its phases, its index
        return ({} if level is None
                else {"phases": level.members(seg), "skill_index": level.index(seg)})

    topics = fit_topics(run_dir)
    extra = logs   # --logs: also where the training logs may be (the derived goal tests)
    logs = start_logs(run_dir, cfg.heldout_demos, cfg.heldout_seed, engine, demos, fit_ids,
                      logs)
    out_dir = ensure_writable_dir(run_dir / EVALUATE_DIR)
    remove_stale_temps(out_dir)
    goals = goal_specs(run_dir, cfg.goal_test, cfg.goal_quantile, engine, extra) or {}
    tasks: list[Task] = []
    for seg in segments or skills:
        if cfg.replay:
            for log, heldout in logs:
                tasks.append(Task(str(log), heldout, seg, REPLAY_ROLE, 0, None,
                                  cfg.horizon_factor, None, str(out_dir), topics,
                                  goal=goals.get(seg), **phase_fields(seg)))
        skill = skill_of.get(seg)
        for role, name, rank in compared(selection, skill, cfg.spaces) if skill else []:
            for log, heldout in logs:
                save = (str(out_dir / ROLLOUTS_DIR / LogSource(log).demo_id
                            / f"{seg}__{name}.mcap")
                        if cfg.save_rollouts else None)
                tasks.append(Task(str(log), heldout, seg, role, rank, fits[(skill, name)],
                                  cfg.horizon_factor, save, str(out_dir), topics, cfg.handoff,
                                  goals.get(seg), **phase_fields(seg)))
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
    if cfg.handoff:   # the no-policy control, once per (start, segment), on every row of it
        controls = [ControlTask(str(log), seg, str(out_dir)) for log, _ in logs
                    for seg in segments or skills if next_segment(seg, skills) is not None]
        control = {}
        for c, out in zip(controls, run_tasks(run_control, controls, engine, "handoff control")):
            demo = LogSource(Path(c.log)).demo_id
            control[demo, c.segment] = batch.result(f"{demo}/{c.segment}/{CONTROL_NAME}", out)
        for r in rows:
            r["handoff_control"] = control.get((r["demo_id"], r["segment"]))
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
        "demos": [LogSource(p).demo_id for p, _ in logs], "segments": list(segments or skills),
        "spaces": list(cfg.spaces),
        "skills": {s: skill_of.get(s) for s in segments or skills},
        "success": {f"{r['segment']}/{r['role']}": [r["successes"], r["rollouts"]]
                    for r in st.iter_rows(named=True)},
        "failed": failures})
    return batch.finish(result)

"""evaluate's work item: one rollout (a fit, or the demonstration's own commands, from one
segment start of one log), its measurements, and the stored result that lets a rerun resume."""

from __future__ import annotations

import functools
import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sas_pipe import __version__
from sas_pipe.artifacts.evaluation import PATH_KEY, REPLAY_NAME, REPLAY_ROLE
from sas_pipe.artifacts.selection import Fit
from sas_pipe.closedloop.demotrack import DemoTrack, read_track
from sas_pipe.closedloop.goaltests import GoalSpec
from sas_pipe.closedloop.handoff import EndState, handoff_from, next_segment
from sas_pipe.closedloop.phases import skill_start
from sas_pipe.closedloop.rollout import (
    RolloutResult,
    action_distance,
    path_distance,
    replay_rollout,
    rollout,
)
from sas_pipe.closedloop.startstate import DemoLog, SegmentSpan, read_demo_log
from sas_pipe.digests import cached_file_digest, code_digest_of, source_closure
from sas_pipe.fsutil import write_json_atomic
from sas_pipe.programs.registry import column_ranges
from sas_pipe.robot.interface import GoalTest

ROLLOUTS_DIR = "rollouts"
PARTS_DIR = "parts"


def rollout_sources() -> list[Path]:
    """The source files a stored rollout's key covers: this module and its import closure."""
    return source_closure([Path(__file__)])


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """Digest of the code that runs and measures a rollout: this module and every sas_pipe
    module it imports, transitively (the simulator, the robot, the programs, the log encoding,
    the fit's reader), and the simulator's model files. A stored rollout made by other code is
    stale even when the version number did not change."""
    return code_digest_of([Path(__file__)])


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
    handoff: bool = False                  # also the handoff test from the rollout's end
    goal: GoalSpec | None = None           # the derived goal test; None: the demonstrator's
    # a skill of the phase level (`segment` is its name): its phases and its index; it starts
    # at its first step in the log, after the logged commands from its segment's saved start
    phases: tuple[str, ...] | None = None
    skill_index: int | None = None


@dataclass(frozen=True)
class Where:
    """Where a task's rollout runs in its log: the recorded segment whose saved state it
    restores, the span it starts at and is measured against, the demonstrated steps its
    horizon is from, its default goal test and its index (evaluation.parquet's)."""

    segment: str
    span: SegmentSpan
    n_steps: int
    goal: GoalTest
    index: int


def where(task: Task, log: DemoLog) -> Where:
    if task.phases is None:
        span = log.spans[task.segment]
        return Where(task.segment, span, span.n_steps, log.robot.goal(task.segment),
                     log.robot.skill_index(task.segment))
    start = skill_start(log, task.phases)
    # a skill's goal is where the demonstrator ends its last phase (a segment's last: the
    # segment's goal test), as in the chain
    return Where(start.segment, SegmentSpan(task.segment, start.first_step, start.last_step),
                 start.n_steps, log.robot.goal(task.phases[-1]), int(task.skill_index))


@functools.lru_cache(maxsize=4)
def load_start_log(log_path: str) -> tuple[DemoLog, DemoTrack]:
    """A log's start states and demonstrated track, cached per worker (tasks of one log run
    back to back)."""
    log = read_demo_log(log_path)
    n = max(s.last_step for s in log.spans.values()) + 1
    return log, read_track(log.path, log.record_config().control_rate_hz, n, log.robot)


def task_key(task: Task) -> str:
    """What a rollout's result depends on: the code that runs it (`code_digest`), the log's
    content (its SHA-256: a touched log keeps its rollouts, a log with other bytes of the same
    size does not), the segment, the fit (basis, policy basis and weights), the topics its
    programs read and the horizon. A stored result with another key is stale. The role is not part of it: the
    same fit run as "chosen" by one invocation and as one of "all" by another is the same
    rollout."""
    log = Path(task.log)
    h = hashlib.sha256()
    fit = task.fit
    for part in (__version__, code_digest(), str(log.resolve()), cached_file_digest(log),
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
    if task.handoff:
        h.update(b"handoff")
    if task.goal is not None:   # hashed only when derived: the demonstrator's keeps its keys
        h.update(repr(("goal", task.goal.digest_part())).encode())
    if task.phases is not None:  # a skill of the phase level: its phases and index
        h.update(repr(("phases", task.phases, task.skill_index)).encode())
    return h.hexdigest()


def task_name(task: Task) -> str:
    return REPLAY_NAME if task.fit is None else task.fit.abstraction


def part_path(task: Task) -> Path:
    """Where one rollout's result is kept (RUN/evaluate/parts/<demo>/<segment>__<name>.json)."""
    log = Path(task.log)
    run_eval = Path(task.out_dir)
    return run_eval / PARTS_DIR / log.stem / f"{task.segment}__{task_name(task)}.json"


def stored_part(part: Path, key: str) -> dict | None:
    """The result stored at `part` under `key`, or None: no file, one that does not read, or
    one stored under another key (the code or the inputs changed since)."""
    if not part.is_file():
        return None
    try:
        stored = json.loads(part.read_text())
    except (OSError, ValueError):
        return None
    return stored if isinstance(stored, dict) and stored.get("key") == key else None


def run_one(task: Task) -> dict:
    """One rollout and its measurements (a top-level function: the engine's work item).

    The result is also stored atomically under RUN/evaluate/parts/ with its `task_key`, and a
    rerun returns a stored result with the same key instead of running again, so an
    interrupted evaluation resumes where it stopped."""
    part, key = part_path(task), task_key(task)
    stored = stored_part(part, key)
    if stored is not None:
        return {**stored["row"], "heldout": task.heldout, "role": task.role,
                "rank": None if task.fit is None else task.rank}
    row = _run_one(task)
    write_json_atomic(part, {"key": key, "row": row})
    return row


def _run_one(task: Task) -> dict:
    t0 = time.perf_counter()
    log, track = load_start_log(task.log)
    at = where(task, log)
    span = at.span
    fit = task.fit
    goal = at.goal if task.goal is None else task.goal.test(log.robot)
    if fit is None:
        return _replay_row(task, log, track, t0, goal, at)
    has_next = task.handoff and next_segment(task.segment, log.robot.skills) is not None
    end = (EndState(task.segment, span.first_step,
                    math.ceil(task.horizon_factor * span.n_steps), log.robot, goal)
           if task.handoff and has_next else None)
    res = rollout(log, track, at.segment, fit, horizon_factor=task.horizon_factor,
                  save_log=None if task.save_log is None else Path(task.save_log),
                  topics=task.topics, observer=end, goal=goal, start_step=span.first_step,
                  n_steps=at.n_steps)
    _, demo_u = track.actions(fit.motor, span.first_step, span.last_step, fit.motor_columns)
    lo, hi = column_ranges(fit.motor, fit.motor_columns, log.robot.parameters())
    handoff = None
    if task.handoff:   # the last segment's handoff is its goal test
        handoff = handoff_from(log, task.segment, *end.state) if end else res.success
    return _measured_row(task, log, track, res, t0, at, role=task.role,
                         abstraction=fit.abstraction, motor=fit.motor, rank=task.rank,
                         action_dist=action_distance(res.actions, demo_u, lo, hi),
                         off_support_frac=res.off_support_frac, handoff=handoff)


def _measured_row(task: Task, log: DemoLog, track: DemoTrack, res: RolloutResult, t0: float,
                  at: Where, **what: object) -> dict:
    """One row of evaluation.parquet: the rollout's start, `what` ran (role, abstraction,
    motor, rank, action_dist, off_support_frac, handoff) and what it did, measured against the
    demonstration (a skill of the phase level: its first visit)."""
    span = at.span
    end = min(span.last_step + 1, track.n_steps - 1)   # the state the segment ended in
    return {
        "demo_id": log.demo_id, "seed": log.seed, "heldout": task.heldout,
        "segment": task.segment, "segment_index": at.index, **what,
        "success": res.success, "steps": res.steps, "demo_steps": at.n_steps,
        "max_steps": res.max_steps, "step_ratio": res.steps / at.n_steps,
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


def _replay_row(task: Task, log: DemoLog, track: DemoTrack, t0: float, goal,
                at: Where) -> dict:
    res = replay_rollout(log, track, at.segment, goal=goal, start_step=at.span.first_step)
    return _measured_row(task, log, track, res, t0, at, role=REPLAY_ROLE, abstraction=REPLAY_NAME,
                         motor="all", rank=None, action_dist=float("nan"),
                         off_support_frac=float("nan"), handoff=None)

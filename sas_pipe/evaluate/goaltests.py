"""evaluate's derived goal tests (`--goal-test derived`, closedloop/goaltests.py): derived once
from the training demonstrations' end states and kept in RUN/evaluate/goal_tests.json under a
key over the code, the training logs' contents, the quantile and the skills, so the per-skill
rollouts, the handoff and the chain of one run judge by the same tests; a stale file is derived
again."""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Sequence
from pathlib import Path

from sas_pipe import __version__
from sas_pipe.artifacts.goaltests import goal_tests_path, read_goal_tests, write_goal_tests
from sas_pipe.artifacts.selection import fitted_tables
from sas_pipe.batch import Batch
from sas_pipe.closedloop import goaltests
from sas_pipe.closedloop.goaltests import GoalSpec, derive, end_values
from sas_pipe.closedloop.heldout import run_robot
from sas_pipe.closedloop.startstate import read_demo_log
from sas_pipe.digests import cached_file_digest, code_digest_of
from sas_pipe.engine import EngineConfig, run_tasks
from sas_pipe.errors import RunDirError
from sas_pipe.logs.sources import run_logs


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    return code_digest_of([Path(goaltests.__file__)])


def training_logs(run_dir: Path, extra: Sequence[str | os.PathLike[str]] = ()) -> list[Path]:
    """The logs of the feature tables the selection was fitted on (RUN/logs and the `extra`
    paths, evaluate's --logs), by id; a one-line error naming those missing (their end states
    cannot be read)."""
    ids = sorted(p.stem for p in fitted_tables(run_dir))
    try:
        found = {src.demo_id: src.path for src in run_logs(run_dir, extra)}
    except RunDirError:
        found = {}
    missing = [i for i in ids if i not in found]
    if missing or not ids:
        raise RunDirError(run_dir, "the derived goal tests read the training demonstrations' "
                          f"end states, but {len(missing)} of their {len(ids)} logs are not in "
                          f"RUN/logs ({', '.join(missing[:3]) or 'no fitted tables'})",
                          "copy the logs back, or run with --goal-test demonstrator")
    return [found[i] for i in ids]


def log_ends(path: str) -> dict[str, tuple[dict[str, float], bool]]:
    """One training log's end values of every skill (the engine's work item)."""
    log = read_demo_log(path)
    return end_values(log, log.robot.skills)


def goal_key(logs: Sequence[Path], quantile: float, skills: Sequence[str]) -> str:
    h = hashlib.sha256()
    for part in (__version__, code_digest(), quantile, list(skills)):
        h.update(repr(part).encode())
    for p in logs:
        h.update(repr((p.name, cached_file_digest(p))).encode())
    return h.hexdigest()


def goal_specs(run_dir: Path, rule: str, quantile: float, engine: EngineConfig,
               extra: Sequence[str | os.PathLike[str]] = ()) -> dict[str, GoalSpec] | None:
    """skill -> its derived GoalSpec (stored in RUN/evaluate/goal_tests.json, derived where
    missing or stale); None for the demonstrator's rule."""
    if rule == "demonstrator":
        return None
    robot = run_robot(run_dir)
    logs = training_logs(run_dir, extra)
    key = goal_key(logs, quantile, robot.skills)
    path = goal_tests_path(run_dir)
    stored = read_goal_tests(path)
    if stored is not None and stored.get("key") == key:
        return {s: GoalSpec.from_dict(d) for s, d in stored["skills"].items()}
    batch = Batch("derive goal tests")
    ends = []
    for p, out in zip(logs, run_tasks(log_ends, [str(p) for p in logs], engine,
                                      "derive goal tests")):
        got = batch.result(f"{p.stem}/goal_tests", out)
        if got is not None:
            ends.append(got)
    if batch.failures:
        raise batch.error()   # a test from part of the demonstrations is not the run's
    specs = derive(robot, ends, robot.skills, quantile)
    write_goal_tests(path, {"key": key, "version": __version__, "rule": rule,
                            "quantile": quantile, "demos": [p.stem for p in logs],
                            "skills": {s: spec.to_dict() for s, spec in specs.items()}})
    return specs

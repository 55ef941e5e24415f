"""The held-out demonstrations a closed-loop run starts from: logs whose feature tables were
not fitted on, recorded into RUN/evaluate/logs when the run has too few (evaluate and refine)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from sas_pipe.artifacts.evaluation import EVALUATE_DIR
from sas_pipe.artifacts.run_robot import recorded_robot
from sas_pipe.closedloop.startstate import read_demo_log
from sas_pipe.constants import LOGS_DIR
from sas_pipe.engine import EngineConfig, run_tasks
from sas_pipe.errors import RunDirError, UnknownNameError
from sas_pipe.fsutil import ensure_writable_dir, remove_stale_temps, stage_entry
from sas_pipe.logs.sources import LogSource, logs_by_id
from sas_pipe.logs.sources import run_logs as find_run_logs
from sas_pipe.robot.interface import Robot
from sas_pipe.robot.recording import DemoTask, log_path, record_one


def _record_manifest(run_dir: Path) -> dict:
    """The record stage's entry of RUN/manifest.json ({} if there is none; a damaged manifest
    is a one-line ManifestError, not the default config silently)."""
    return stage_entry(run_dir, "record")


def run_robot(run_dir: str | os.PathLike[str]) -> Robot:
    """The robot a run was recorded with (its record manifest's; the default robot where the
    manifest names none: a run recorded before the name was kept, or logs from elsewhere)."""
    return recorded_robot(run_dir)


def _run_seeds(run_dir: Path) -> list[int]:
    rec = _record_manifest(run_dir)
    if rec.get("seeds"):
        return [int(s) for s in rec["seeds"]]
    return [read_demo_log(p).seed for _, p in sorted(logs_by_id(run_dir / LOGS_DIR).items())]


def _record_robot(run_dir: Path) -> tuple[str, object]:
    """(the robot's name, its config) the run was recorded with (the record manifest's; a
    manifest without a robot name is the default robot's, and without a config its defaults)."""
    rec = _record_manifest(run_dir)
    robot = run_robot(run_dir)
    return robot.name, robot.config(rec.get("config") or None)


def record_heldout(run_dir: Path, n: int, first_seed: int, engine: EngineConfig) -> list[Path]:
    """Make sure RUN/evaluate/logs holds n successful demonstrations with seeds >= first_seed
    (records missing ones with the run's robot and record config, at most 2n seeds tried)."""
    eval_dir = run_dir / EVALUATE_DIR
    logs = ensure_writable_dir(eval_dir / LOGS_DIR)
    remove_stale_temps(logs)
    robot, cfg = _record_robot(run_dir)
    seed, tried = first_seed, 0
    have: list[Path] = []
    while len(have) < n and tried < 2 * n:
        want = n - len(have)
        tasks = [DemoTask(str(eval_dir), s, cfg, robot=robot) for s in range(seed, seed + want)]
        for task, out in zip(tasks, run_tasks(record_one, tasks, engine, "record held-out")):
            if out.ok and out.result.success:
                have.append(log_path(eval_dir, task.seed))
        seed += want
        tried += want
    return have


def start_logs(run_dir: Path, heldout_demos: int, heldout_seed: int | None,
               engine: EngineConfig,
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
                raise UnknownNameError("demonstration", name, sorted(known))
        return [(known[name], name not in fit_ids) for name in demos]
    if heldout_seed is not None and heldout_demos > 0:
        # asked by seed (a test set apart from the validation one): exactly the first N
        # successful demonstrations from that seed on, recorded where missing, whatever other
        # held-out logs RUN/evaluate/logs holds (it used to take those first)
        chosen_logs = record_heldout(run_dir, heldout_demos, heldout_seed, engine)
        return [(p, True) for p in sorted(chosen_logs)]
    pool = {**{k: p for k, p in run_logs.items() if k not in fit_ids}, **eval_logs}
    if 0 < heldout_demos and len(pool) < heldout_demos:
        seeds = _run_seeds(run_dir) + [read_demo_log(p).seed for p in eval_logs.values()]
        first = max(seeds, default=-1) + 1
        for p in record_heldout(run_dir, heldout_demos - len(pool), first, engine):
            pool[LogSource(p).demo_id] = p
    if not pool:
        raise RunDirError(run_dir, "no held-out demonstrations to start from",
                          "give --heldout N (N >= 1) or --demos NAME")
    chosen = sorted(pool.items())
    if heldout_demos:          # 0: every held-out log there is, none recorded
        chosen = chosen[:heldout_demos]
    return [(p, True) for _, p in chosen]

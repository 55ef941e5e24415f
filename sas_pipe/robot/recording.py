"""Recording one demonstration to one log: RUN/logs/<demo_id>.mcap for a seed, by a registered
robot (a work item of the record stage, and of evaluate's and refine's held-out starts)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sas_pipe.constants import LOGS_DIR, METADATA_NAME
from sas_pipe.errors import InputFileError
from sas_pipe.fsutil import atomic_output
from sas_pipe.logs import LogWriter
from sas_pipe.logs.integrity import log_damage
from sas_pipe.logs.reader import finished_mcap_metadata
from sas_pipe.robot.interface import demo_name
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOT_KEY, ROBOTS


class _DemoFailed(Exception):
    """Raised inside atomic_output so a failed demonstration's temp log is deleted."""


@dataclass(frozen=True)
class DemoTask:
    """One work item: a seed, where its log goes, the robot (a registered name) and its
    config, and whether a failure is kept."""

    run_dir: str
    seed: int
    cfg: Any
    keep_failed: bool = False
    robot: str = DEFAULT_ROBOT


@dataclass
class DemoResult:
    demo_id: str
    seed: int
    status: str            # "recorded", "failed" (left out), "kept-failed", "existing"
    success: bool
    failure: str = ""
    sim_s: float = 0.0
    wall_s: float = 0.0


def log_path(run_dir: str | Path, seed: int) -> Path:
    return Path(run_dir) / LOGS_DIR / f"{demo_name(seed)}.mcap"


def existing_log(path: Path) -> tuple[dict[str, str] | None, str]:
    """(the log's sas_pipe metadata, "") if `path` is a complete log, else (None, why not).

    Complete means: it opens, its summary section (written last) is there, it holds the
    metadata record that record writes at the end, and its chunks and attachments pass their
    CRCs. A log cut short (a full disk, a copy interrupted) or damaged (flipped bytes) fails
    this and is recorded again: featurize's "record it again" is then what record does.
    """
    if path.is_dir():
        return None, "a directory stands at its name"
    meta, why = finished_mcap_metadata(path)
    if meta is None:
        return None, why
    ours = meta.get(METADATA_NAME)
    if not ours or "config" not in ours:
        return None, f"it has no {METADATA_NAME} metadata record"
    damaged = log_damage(path)
    if damaged:
        return None, f"it is damaged ({damaged})"
    return ours, ""


def identity_mismatch(meta: dict[str, str], seed: int, robot: str = DEFAULT_ROBOT) -> str:
    """'' if a log's metadata says it is the demonstration of `seed` by `robot`, else what it
    says (a log without a robot name is the default robot's)."""
    got_robot = meta.get(ROBOT_KEY) or DEFAULT_ROBOT
    if got_robot != robot:
        return f"its metadata says robot {got_robot!r}, not {robot!r}"
    want = demo_name(seed)
    got_seed, got_id = meta.get("seed"), meta.get("demo_id")
    if got_seed is not None and str(got_seed) != str(seed):
        return f"its metadata says seed {got_seed} ({got_id or '?'}), not seed {seed}"
    if got_id is not None and got_id != want:
        return f"its metadata says demonstration {got_id}, not {want}"
    return ""


def record_one(task: DemoTask) -> DemoResult:
    """Record one seed (a top-level function: the engine runs it in a worker process)."""
    demo_id = demo_name(task.seed)
    target = log_path(task.run_dir, task.seed)
    if target.is_dir() and not target.is_symlink():
        raise InputFileError(target, "a directory stands at this log's name; move it away "
                             "and record again")
    if target.exists():
        meta, _why = existing_log(target)
        if meta is not None:
            return DemoResult(demo_id, task.seed, "existing", meta.get("success") == "true")
        target.unlink()  # broken (check_existing_logs said so): record it again
    t0 = time.perf_counter()
    outcome = None
    try:
        with atomic_output(target) as tmp:
            with open(tmp, "wb") as stream:
                writer = LogWriter(stream)
                outcome = ROBOTS[task.robot].record_demo(writer, task.seed, task.cfg, demo_id)
                writer.finish()
            if not outcome.success and not task.keep_failed:
                raise _DemoFailed
    except _DemoFailed:
        pass
    sim_s = outcome.steps / task.cfg.control_rate_hz
    wall = time.perf_counter() - t0
    if outcome.success:
        status = "recorded"
    else:
        status = "kept-failed" if task.keep_failed else "failed"
    return DemoResult(demo_id, task.seed, status, outcome.success, outcome.failure, sim_s, wall)

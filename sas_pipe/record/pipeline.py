"""The record stage: `record(run_dir, cfg, engine)` -> RUN/logs/<demo_id>.mcap, one per seed."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from sas_pipe import __version__
from sas_pipe.constants import LOGS_DIR
from sas_pipe.engine import EngineConfig, run_tasks
from sas_pipe.errors import ConfigError, RunDirError
from sas_pipe.fsutil import atomic_output, ensure_writable_dir, remove_stale_temps, update_manifest
from sas_pipe.record.config import RecordConfig
from sas_pipe.record.mcap_log import demo_name, make_log_writer, record_demo


class _DemoFailed(Exception):
    """Raised inside atomic_output so a failed demonstration's temp log is deleted."""


@dataclass(frozen=True)
class DemoTask:
    """One work item: a seed, where its log goes, and whether a failure is kept."""

    run_dir: str
    seed: int
    cfg: RecordConfig
    keep_failed: bool = False


@dataclass
class DemoResult:
    demo_id: str
    seed: int
    status: str            # "recorded", "failed" (left out), "kept-failed", "existing"
    success: bool
    failure: str = ""
    sim_s: float = 0.0
    wall_s: float = 0.0


@dataclass
class RecordSummary:
    """What a record batch did; `line()` is the one-line report the CLI prints."""

    results: list[DemoResult] = field(default_factory=list)
    errors: dict[str, str] = field(default_factory=dict)   # demo_id -> error inside a worker
    wall_s: float = 0.0

    @property
    def succeeded(self) -> int:
        return sum(r.success for r in self.results)

    @property
    def failed(self) -> int:
        return sum(not r.success for r in self.results) + len(self.errors)

    @property
    def sim_s(self) -> float:
        return sum(r.sim_s for r in self.results)

    def line(self) -> str:
        existing = sum(r.status == "existing" for r in self.results)
        rtf = self.sim_s / self.wall_s if self.wall_s > 0 else float("nan")
        extra = f", {existing} already recorded" if existing else ""
        return (f"record: {self.succeeded} succeeded, {self.failed} failed{extra}; "
                f"{self.sim_s:.1f} s simulated in {self.wall_s:.1f} s wall, "
                f"real-time factor {rtf:.1f}x")


def log_path(run_dir: str | Path, seed: int) -> Path:
    return Path(run_dir) / LOGS_DIR / f"{demo_name(seed)}.mcap"


def record_one(task: DemoTask) -> DemoResult:
    """Record one seed (a top-level function: the engine runs it in a worker process)."""
    demo_id = demo_name(task.seed)
    target = log_path(task.run_dir, task.seed)
    if target.exists():
        return DemoResult(demo_id, task.seed, "existing", True)
    t0 = time.perf_counter()
    ep = None
    try:
        with atomic_output(target) as tmp:
            with open(tmp, "wb") as stream:
                writer = make_log_writer(stream)
                ep = record_demo(writer, task.seed, task.cfg, demo_id)
                writer.finish()
            if not ep.demo.success and not task.keep_failed:
                raise _DemoFailed
    except _DemoFailed:
        pass
    sim_s = ep.step_count / task.cfg.control_rate_hz
    wall = time.perf_counter() - t0
    if ep.demo.success:
        status = "recorded"
    else:
        status = "kept-failed" if task.keep_failed else "failed"
    return DemoResult(demo_id, task.seed, status, ep.demo.success, ep.demo.failure, sim_s, wall)


def record(run_dir: str | Path, cfg: RecordConfig | None = None, engine: EngineConfig | None = None,
           *, demos: int = 20, seed: int = 0, keep_failed: bool = False) -> RecordSummary:
    """Record `demos` demonstrations with seeds seed, seed+1, ... into RUN/logs.

    Logs that already exist are complete (they are renamed into place only when finished) and
    are skipped, so an interrupted batch run again records only what is missing."""
    cfg = cfg or RecordConfig()
    engine = engine or EngineConfig(progress=False)
    if isinstance(demos, bool) or not isinstance(demos, int) or demos <= 0:
        raise ConfigError("demos", demos, "a whole number >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError("seed", seed, "a whole number >= 0")
    run_dir = Path(run_dir)
    if run_dir.exists() and not run_dir.is_dir():
        raise RunDirError(run_dir, "is a file, not a directory", "give a directory path")
    logs = ensure_writable_dir(run_dir / LOGS_DIR)
    remove_stale_temps(logs)
    tasks = [DemoTask(str(run_dir), seed + i, cfg, keep_failed) for i in range(demos)]
    t0 = time.perf_counter()
    outcomes = run_tasks(record_one, tasks, engine, label="record")
    summary = RecordSummary(wall_s=time.perf_counter() - t0)
    for task, out in zip(tasks, outcomes):
        if out.ok:
            summary.results.append(out.result)
        else:
            summary.errors[demo_name(task.seed)] = out.error or "unknown error"
    update_manifest(run_dir, "record", {
        "version": __version__, "config": json.loads(cfg.to_json()), "seeds": [t.seed for t in tasks],
        "keep_failed": keep_failed,
        "succeeded": [r.demo_id for r in summary.results if r.success],
        "failed": {**{r.demo_id: r.failure for r in summary.results if not r.success},
                   **summary.errors},
    })
    return summary

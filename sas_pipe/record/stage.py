"""The record stage: `record(run_dir, cfg, engine)` -> RUN/logs/<demo_id>.mcap, one per seed."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from sas_pipe import __version__
from sas_pipe.batch import Batch
from sas_pipe.constants import DEFAULT_DEMOS, LOGS_DIR
from sas_pipe.engine import EngineConfig, run_tasks
from sas_pipe.errors import ConfigError, RunDirError
from sas_pipe.fsutil import ensure_writable_dir, remove_stale_temps, update_manifest
from sas_pipe.record.config import RecordConfig
from sas_pipe.robot.interface import ROBOT_KEY
from sas_pipe.robot.recording import (
    DemoResult,
    DemoTask,
    demo_name,
    existing_log,
    identity_mismatch,
    log_path,
    record_one,
)
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS
from sas_pipe.runlock import run_lock


@dataclass
class RecordSummary:
    """What a record batch did; `line()` is the one-line report the CLI prints."""

    results: list[DemoResult] = field(default_factory=list)
    failures: dict[str, str] = field(default_factory=dict)  # demo_id -> cause (left out)
    wall_s: float = 0.0
    repaired: list[str] = field(default_factory=list)      # broken logs recorded again

    @property
    def succeeded(self) -> int:
        """Demonstrations recorded successfully by this batch (not the ones already there)."""
        return sum(r.success and r.status != "existing" for r in self.results)

    @property
    def failed(self) -> int:
        """Demonstrations of this batch that failed: an error, or a failed task left out."""
        return len(self.failures)

    @property
    def kept_failed(self) -> int:
        """Failed tasks kept as data (--keep-failed): not failed items."""
        return sum(r.status == "kept-failed" for r in self.results)

    @property
    def sim_s(self) -> float:
        return sum(r.sim_s for r in self.results)

    def line(self) -> str:
        existing = sum(r.status == "existing" for r in self.results)
        extra = f", {self.kept_failed} kept with success=false" if self.kept_failed else ""
        extra += f", {existing} already recorded" if existing else ""
        if self.sim_s > 0 and self.wall_s > 0:
            speed = (f"; {self.sim_s:.1f} s simulated in {self.wall_s:.1f} s wall, "
                     f"real-time factor {self.sim_s / self.wall_s:.1f}x")
        else:
            speed = ""  # nothing was simulated: no speed to report
        return f"record: {self.succeeded} succeeded, {self.failed} failed{extra}{speed}"

    def item_lines(self) -> list[str]:
        """One line per demonstration of the batch (`-v`)."""
        out = []
        for r in self.results:
            what = {"recorded": "recorded", "existing": "already recorded",
                    "kept-failed": "kept with success=false", "failed": "left out"}[r.status]
            why = f" ({r.failure})" if r.failure else ""
            time = f", {r.sim_s:.1f} s simulated in {r.wall_s:.1f} s" if r.sim_s else ""
            out.append(f"  {r.demo_id} (seed {r.seed}): {what}{why}{time}")
        return out


def config_differences(old_json: str, cfg: RecordConfig) -> list[str]:
    """The fields (as 'key=new (log: old)') where a log's recorded config differs from cfg."""
    try:
        old = json.loads(old_json)
    except ValueError:
        return ["config (unreadable in the log)"]
    new = json.loads(cfg.to_json())
    return [f"{k}={new.get(k)!r} (log: {old.get(k)!r})" for k in sorted(set(old) | set(new))
            if old.get(k) != new.get(k)]


def check_existing_logs(run_dir: Path, seeds: list[int], cfg: RecordConfig,
                        robot: str = DEFAULT_ROBOT) -> list[str]:
    """Refuse to add to logs recorded with another config; return the broken logs' notes.

    A batch of one run must come from one config: the manifest records one, and select sums
    the demonstrations as samples of one world. Broken logs are not refused: record_one
    records them again.
    """
    broken = []
    for seed in seeds:
        path = log_path(run_dir, seed)
        if not path.exists() or path.is_dir():   # a directory: that item fails (record_one)
            continue
        meta, why = existing_log(path)
        if meta is None:
            broken.append(f"{path.name}: {why}; recording it again")
            continue
        other = identity_mismatch(meta, seed, robot)
        if other:
            # Not recorded over: it is a good log, of another demonstration.
            raise RunDirError(path, f"is not the log of seed {seed} ({other})",
                              "move it away (or to the name of the seed it holds) and record "
                              "again")
        diff = config_differences(meta["config"], cfg)
        if diff:
            raise RunDirError(path, f"was recorded with another config ({'; '.join(diff[:3])})",
                              "record with the same --config, or into a new run directory")
    return broken


def record(run_dir: str | Path, cfg: RecordConfig | None = None, engine: EngineConfig | None = None,
           *, demos: int = DEFAULT_DEMOS, seed: int = 0, keep_failed: bool = False,
           robot: str = DEFAULT_ROBOT) -> RecordSummary:
    """Record `demos` demonstrations by `robot` (a registered name: sas_pipe.robot.registry)
    with seeds seed, seed+1, ... into RUN/logs; `cfg` is that robot's config (its
    `config_class`; default its defaults).

    Logs that already exist are complete (they are renamed into place only when finished) and
    are skipped, so an interrupted batch run again records only what is missing. A
    demonstration that fails (an error, or its task not done, unless `keep_failed`) does not
    stop the others; after writing them, BatchError (sas_pipe.batch) names it and carries
    this summary."""
    impl = ROBOTS[robot]   # an unknown name: one line listing the registered robots
    if cfg is None or (not isinstance(cfg, impl.config_class) and cfg == RecordConfig()):
        cfg = impl.config()   # the default robot's defaults stand for any robot's defaults
    if not isinstance(cfg, impl.config_class):
        raise ConfigError("config", type(cfg).__name__,
                          f"robot {robot!r}'s config ({impl.config_class.__name__})")
    engine = engine or EngineConfig(progress=False)
    if isinstance(demos, bool) or not isinstance(demos, int) or demos <= 0:
        raise ConfigError("demos", demos, "a whole number >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError("seed", seed, "a whole number >= 0")
    run_dir = Path(run_dir)
    if run_dir.exists() and not run_dir.is_dir():
        raise RunDirError(run_dir, "is a file, not a directory", "give a directory path")
    with run_lock(run_dir, "record"):
        logs = ensure_writable_dir(run_dir / LOGS_DIR)
        remove_stale_temps(logs)
        tasks = [DemoTask(str(run_dir), seed + i, cfg, keep_failed, robot) for i in range(demos)]
        repaired = check_existing_logs(run_dir, [t.seed for t in tasks], cfg, robot)
        t0 = time.perf_counter()
        outcomes = run_tasks(record_one, tasks, engine, label="record", quick_here=True)
        summary = RecordSummary(wall_s=time.perf_counter() - t0, repaired=repaired)
        batch = Batch("record")
        for task, out in zip(tasks, outcomes):
            res = batch.result(demo_name(task.seed), out)
            if res is None:
                continue
            summary.results.append(res)
            if res.status == "failed":
                # The batch policy: the demonstration is an item that failed (its log is not
                # written), whatever the reason. --keep-failed asks for such logs as data.
                batch.fail(res.demo_id, f"{res.failure} (left out; --keep-failed keeps it)")
        summary.failures = batch.failures
        update_manifest(run_dir, "record", {
            "version": __version__, ROBOT_KEY: robot, "config": json.loads(cfg.to_json()),
            "seeds": [t.seed for t in tasks], "keep_failed": keep_failed,
            "succeeded": [r.demo_id for r in summary.results if r.success],
            "kept_failed": {r.demo_id: r.failure for r in summary.results
                            if r.status == "kept-failed" or (r.status == "existing"
                                                             and not r.success)},
            "failed": dict(batch.failures),
        })
    return batch.finish(summary)

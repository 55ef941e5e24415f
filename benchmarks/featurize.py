"""Featurize throughput: control steps per second per core for whole logs.

    python benchmarks/featurize.py [--steps N] [--log PATH ...] [--repeats R] [--profile N]
                                   [--library]

Without --log it writes a synthetic Spangle log (sas_pipe/robot/spangle/testing/featurize_log.py: every topic at
its real rate, 160x120 PNG frames from both cameras at 10 Hz, TF and contacts too) of N control
steps; with --log it times the given recorded logs (bare .mcap files or rosbag2 directories).
Each log is featurized by the stage (`featurize(run, cfg, engine, logs=[log])`, one worker:
in this process) into a scratch run: open, check, hash, stream, every program, Parquet write.
Every program runs unless --library (the default library's programs only, as
`sas-pipe featurize` runs by default). Steps/s is per core: CPU time, best of --repeats.
--profile N prints the top N lines of one more run's profile, by own time.

To compare two revisions, run this script from a checkout of each (`git worktree add DIR REV`)
on the same logs, one after the other (or alternating, to share the machine's load), and
compare the tables they write. Target: >= 3000 steps/s per core.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import shutil
import sys
import tempfile
import time
from pathlib import Path

# benchmarks/select.py would shadow the standard library's `select` (subprocess imports it)
sys.path[0] = str(Path(__file__).resolve().parents[1])

import polars as pl

from sas_pipe.engine import EngineConfig
from sas_pipe.featurize import FeaturizeConfig, featurize

TARGET = 3000


def time_log(log: Path, run: Path, cfg: FeaturizeConfig, repeats: int,
             profile_lines: int = 0) -> dict:
    """Best-of-`repeats` CPU time of featurizing `log` alone into `run`, and the table's rows."""
    engine = EngineConfig(workers=1, progress=False)

    def once() -> None:
        shutil.rmtree(run, ignore_errors=True)   # never an up-to-date table: always the work
        run.mkdir(parents=True)
        summary = featurize(run, cfg, engine, logs=[log])
        if summary.failures:
            raise SystemExit(f"error: {log}: {summary.line()}")

    best = best_wall = float("inf")
    for _ in range(repeats):
        t0, w0 = time.process_time(), time.perf_counter()   # CPU: every thread of the process
        once()
        best = min(best, time.process_time() - t0)
        best_wall = min(best_wall, time.perf_counter() - w0)
    tables = sorted((run / "features").glob("*.parquet"))
    n = pl.scan_parquet(tables[0]).select(pl.len()).collect().item()
    lines = ""
    if profile_lines:
        prof = cProfile.Profile()
        prof.runcall(once)
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(profile_lines)
        lines = "\n".join(x for x in buf.getvalue().splitlines()
                          if x.strip() and not x.startswith(("   Ordered", "   List")))
    return {"n": n, "cpu_s": best, "wall_s": best_wall, "profile": lines}


def size_mb(log: Path) -> float:
    files = [log] if log.is_file() else [p for p in log.rglob("*") if p.is_file()]
    return sum(p.stat().st_size for p in files) / 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="steps of the synthetic log")
    ap.add_argument("--log", type=Path, nargs="*", default=[], help="recorded logs to time")
    ap.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    ap.add_argument("--profile", type=int, default=0, help="print this many profile lines")
    ap.add_argument("--library", action="store_true",
                    help="only the default library's programs (featurize's default)")
    args = ap.parse_args()
    cfg = FeaturizeConfig(all_programs=not args.library)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        logs = list(args.log)
        if not logs:
            from sas_pipe.robot.spangle.testing.featurize_log import LogSpec, write_log

            logs = [write_log(tmp / "synthetic.mcap", LogSpec(n_steps=args.steps))]
        for log in logs:
            r = time_log(log, tmp / "run", cfg, args.repeats, args.profile)
            print(f"{log.name}: {r['n']} steps, {size_mb(log):.1f} MB, {r['cpu_s']:.3f} s CPU "
                  f"({r['wall_s']:.3f} s wall) -> {r['n'] / r['cpu_s']:.0f} steps/s per core "
                  f"(target >= {TARGET})")
            if args.profile:
                print(f"--- profile ---\n{r['profile']}")


if __name__ == "__main__":
    main()

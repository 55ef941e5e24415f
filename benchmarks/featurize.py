"""Featurize throughput: control steps per second per core for whole logs.

    python benchmarks/featurize.py [--steps N] [--log PATH ...]

Without --log it writes a synthetic Spangle log (tests/abstractions/synthlog.py: every topic at
its real rate, 160x120 PNG frames from both cameras at 10 Hz, TF and contacts too) of N control
steps and times `featurize_log` on it: open, check, stream, every program of the default
library, Parquet write. With --log it times the given recorded logs instead. Runs in one
process, so steps/s is per core. Target: >= 1000 steps/s per core.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

# The repository root, in place of this script's folder: benchmarks/select.py would shadow the
# standard library's select module.
sys.path[0] = str(Path(__file__).resolve().parents[1])

from sas_pipe.abstractions.config import FeaturizeConfig
from sas_pipe.abstractions.featurize import featurize_log, program_specs
from sas_pipe.abstractions.registry import all_programs


def time_log(log: Path, out: Path, repeats: int) -> tuple[int, float]:
    specs = program_specs(all_programs())
    topics = dict(FeaturizeConfig().topics)
    best = float("inf")
    n = 0
    for _ in range(repeats):
        out.unlink(missing_ok=True)
        t0 = time.process_time()  # CPU time of this process: per core, whatever else runs
        n = featurize_log(log, out, topics, specs)["n_steps"]
        best = min(best, time.process_time() - t0)
    return n, best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="steps of the synthetic log")
    ap.add_argument("--log", type=Path, nargs="*", default=[], help="recorded logs to time")
    ap.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        logs = list(args.log)
        if not logs:
            from tests.abstractions.synthlog import LogSpec, write_log

            logs = [write_log(Path(tmp) / "synthetic.mcap", LogSpec(n_steps=args.steps))]
        for log in logs:
            n, cpu_s = time_log(log, Path(tmp) / "out.parquet", args.repeats)
            size_mb = log.stat().st_size / 1e6
            print(f"{log.name}: {n} steps, {size_mb:.1f} MB, {cpu_s:.3f} s CPU "
                  f"-> {n / cpu_s:.0f} steps/s per core (target >= 1000)")


if __name__ == "__main__":
    main()

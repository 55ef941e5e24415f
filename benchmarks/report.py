"""How long `report` takes for one demonstration with its trends, on one core.

    python benchmarks/report.py RUN_DIR [--demo ID] [--repeat N]
    python benchmarks/report.py --synthetic [--steps N]      # no run at hand: a synthetic one

RUN_DIR needs logs; featurize and select are run first if their outputs are missing (their time
is printed but not counted). The process is pinned to one CPU and BLAS to one thread before
numpy loads, so the figure is a one-core figure. Target: <= 30 s per demonstration.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

# The script's own folder holds the other stages' benchmarks (benchmarks/select.py would shadow
# the standard library's `select`): put the repository root there instead, for tests.report.
sys.path[0] = str(Path(__file__).resolve().parents[1])
# One thread per library, set before numpy, polars or the simulator load: a figure is one
# core's, and two runs side by side do not compete inside each other's thread pools.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "POLARS_MAX_THREADS",
             "RAYON_NUM_THREADS"):
    os.environ[_var] = "1"


def _prepare(run_dir: Path) -> None:
    from sas_pipe import constants as C
    from sas_pipe.artifacts.selection import SELECTION_FILE

    if not any((run_dir / C.FEATURES_DIR).glob("*.parquet")):
        from sas_pipe.featurize import featurize

        t = time.perf_counter()
        featurize(run_dir)
        print(f"featurize (not counted): {time.perf_counter() - t:.1f} s")
    if not (run_dir / C.SELECTION_DIR / SELECTION_FILE).exists():
        from sas_pipe.select import select

        t = time.perf_counter()
        select(run_dir)
        print(f"select (not counted): {time.perf_counter() - t:.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", nargs="?", type=Path)
    ap.add_argument("--demo", default=None)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--synthetic", action="store_true")
    ap.add_argument("--steps", type=int, default=600, help="steps of the synthetic demos")
    args = ap.parse_args()
    tmp = None
    if args.synthetic:
        from sas_pipe.robot.spangle.testing.report_log import DemoSpec
        from sas_pipe.testing.runs import make_run

        tmp = tempfile.TemporaryDirectory()
        args.run_dir = make_run(Path(tmp.name), logs=(DemoSpec("demo_0000", args.steps),
                                                      DemoSpec("demo_0001", args.steps)))
    if args.run_dir is None:
        ap.error("give RUN_DIR or --synthetic")
    _prepare(args.run_dir)

    import polars as pl

    from sas_pipe import constants as C
    from sas_pipe.artifacts.selection import load_trends
    from sas_pipe.report import ReportConfig, report

    totals, cpu = [], []
    for _ in range(args.repeat):
        t, c = time.perf_counter(), time.process_time()
        result = report(args.run_dir, ReportConfig(demo_id=args.demo))
        totals.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    frame = pl.read_parquet(args.run_dir / C.FEATURES_DIR / f"{result.demo_id}.parquet")
    trends = load_trends(args.run_dir)
    print(f"demonstration {result.demo_id}: {frame.height} steps, "
          f"{frame['t'].max():.1f} s simulated; trends: {trends.height} rows "
          f"({trends.select('segment', 'abstraction').unique().height} series)")
    print(f"recording: {result.recording.stat().st_size / 1e6:.2f} MB; "
          f"{len(result.figures)} figures")
    print("phases (last run): " + ", ".join(f"{k} {v:.2f} s" for k, v in result.seconds.items()))
    print(f"report, one demonstration with its trends, one core: best {min(totals):.2f} s "
          f"wall of {len(totals)}, {min(cpu):.2f} s CPU (target <= 30 s; "
          f"load average {os.getloadavg()[0]:.1f})")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()

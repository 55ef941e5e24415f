"""How far a fitted policy's command levels drift from the demonstrated ones along a rollout.

    python benchmarks/level_drift.py RUN_DIR SEGMENT [--demos 3] [--role chosen]

For the held-out demonstrations of RUN/evaluate/logs (the first --demos of them), runs the
segment's chosen fit (evaluate's own `rollout`) from the segment's start and compares, step by
step, the command levels in force m of the rollout (the motor program's m columns, online)
with the demonstration's at the same step of the segment (read by the same motor program from
its log). Prints, per quarter of the demonstrated segment's length, the median over rollouts
and variables of |m - m_demo| / (hi - lo) of the level's declared range. Run it on a selection
made with increments and on one made with `--actions absolute` to compare how the two drift.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])

import numpy as np
import polars as pl

from sas_pipe.abstractions.registry import MOTORS
from sas_pipe.evaluate.actuate import column_ranges
from sas_pipe.evaluate.rollout import rollout
from sas_pipe.evaluate.stage import load_start_log
from sas_pipe.select.outputs import load_fits, load_selection


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("segment")
    ap.add_argument("--demos", type=int, default=3)
    args = ap.parse_args()
    sel = load_selection(args.run_dir)
    name = sel.filter((pl.col("segment") == args.segment) & pl.col("selected"))["abstraction"][0]
    fit = load_fits(args.run_dir)[(args.segment, name)]
    levels = MOTORS[fit.motor]().level_columns()
    lo, hi = column_ranges(fit.motor, levels)
    logs = sorted((args.run_dir / "evaluate" / "logs").glob("*.mcap"))[: args.demos]
    quarters: list[list[float]] = [[], [], [], []]
    for path in logs:
        log, track = load_start_log(str(path))
        span = log.spans[args.segment]
        _, demo_m = track.actions(fit.motor, span.first_step, span.last_step, levels)
        res = rollout(log, track, args.segment, fit, horizon_factor=1.0)
        got = np.array([[f[c] for c in levels] for f in res.features])
        n = min(len(got), len(demo_m))
        err = np.abs(got[:n] - demo_m[:n]) / (hi - lo)
        for k in range(n):
            quarters[min(3, 4 * k // span.n_steps)].extend(err[k].tolist())
        print(f"{path.name}: {n} steps compared, success {res.success}")
    print(f"{args.segment}, {name} ({', '.join(fit.motor_columns)}):")
    for q, errs in enumerate(quarters):
        med = f"{np.median(errs):.4f}" if errs else "n/a"
        p90 = f"{np.percentile(errs, 90):.4f}" if errs else "n/a"
        print(f"  quarter {q + 1} of the segment: median |m - m_demo| / range {med}, p90 {p90}")


if __name__ == "__main__":
    main()

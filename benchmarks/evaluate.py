"""What `sas-pipe evaluate --spaces all` costs: per rollout, per control step, and in total.

    python benchmarks/evaluate.py RUN_DIR [--sample 2] [--spaces 20] [--segments 6]
                                  [--starts 10] [--workers 2]

RUN_DIR needs a selection and held-out logs in RUN_DIR/evaluate/logs (run `sas-pipe evaluate`
once). Two figures:

1. Measured here: `--sample` rollouts per segment (its chosen space, and the worst-ranked
   one, which usually fails and so runs the whole horizon), from the first held-out start,
   in this process on one core, timed in CPU seconds (time.process_time) and wall seconds.
   CPU time is the figure that does not depend on what else the machine runs; the shared
   machine this project is measured on was at times loaded 5-8x, which multiplies wall time.
2. Projected: the job of `--spaces` spaces x `--segments` segments x `--starts` starts with
   `--workers` workers = rollouts x (CPU s per control step) x (control steps per rollout) /
   workers. The steps per rollout come from RUN_DIR/evaluate/evaluation.parquet when it holds
   an evaluation of every eligible space (its real mix of successes, which stop early, and
   failures, which run 1.5x the demonstrated length), otherwise from the sample. Also printed:
   the measured wall time of that evaluation's rollouts (sum of wall_s / workers).

Target: under 30 minutes for 20 spaces x 6 segments x 10 starts with 2 workers.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])
# One thread per library, set before numpy, polars or the simulator load: a figure is one
# core's, and two runs side by side do not compete inside each other's thread pools.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "POLARS_MAX_THREADS",
             "RAYON_NUM_THREADS"):
    os.environ[_var] = "1"


def _sample(run_dir: Path, per_segment: int) -> list[dict]:
    import polars as pl

    from sas_pipe.artifacts.evaluation import EVALUATE_DIR
    from sas_pipe.artifacts.selection import load_fits, load_selection
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.rollout import rollout
    from sas_pipe.closedloop.startstate import read_demo_log
    from sas_pipe.robot.spangle.constants import SEGMENTS

    logs = sorted((run_dir / EVALUATE_DIR / "logs").glob("*.mcap"))
    if not logs:
        sys.exit(f"error: no held-out logs in {run_dir / EVALUATE_DIR / 'logs'}; run "
                 "`sas-pipe evaluate RUN_DIR` once")
    sel = load_selection(run_dir)
    fits = load_fits(run_dir)
    log = read_demo_log(logs[0])   # the start states and the demonstrated track, as evaluate reads them
    track = read_track(log.path, log.record_config().control_rate_hz,
                       max(s.last_step for s in log.spans.values()) + 1)
    out = []
    for seg in SEGMENTS:
        ranked = sel.filter((pl.col("segment") == seg) & pl.col("eligible")
                            & pl.col("rank").is_not_null()).sort("rank")["abstraction"]
        names = list(dict.fromkeys([ranked[0], ranked[-1], *ranked[1:-1]]))[:per_segment]
        for name in names:
            c0, t0 = time.process_time(), time.perf_counter()
            res = rollout(log, track, seg, fits[(seg, name)])
            cpu, wall = time.process_time() - c0, time.perf_counter() - t0
            out.append({"segment": seg, "abstraction": name, "steps": res.steps,
                        "success": res.success, "cpu_s": cpu, "wall_s": wall})
            print(f"  {seg:<11} {name:<24} {res.steps:4d} steps "
                  f"{'success' if res.success else 'failure'}: {cpu:6.2f} s CPU "
                  f"({1e3 * cpu / max(res.steps, 1):5.1f} ms/step), {wall:6.2f} s wall")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--sample", type=int, default=2, help="rollouts measured per segment")
    ap.add_argument("--spaces", type=int, default=20)
    ap.add_argument("--segments", type=int, default=6)
    ap.add_argument("--starts", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    import polars as pl

    print(f"sampled rollouts (one core, {args.sample} per segment):")
    rows = _sample(args.run_dir, args.sample)
    cpu = sum(r["cpu_s"] for r in rows)
    steps = sum(r["steps"] for r in rows)
    ms_step = 1e3 * cpu / steps
    print(f"CPU per control step: {ms_step:.2f} ms ({steps} steps, {cpu:.1f} s CPU); wall "
          f"{1e3 * sum(r['wall_s'] for r in rows) / steps:.2f} ms (load average "
          f"{os.getloadavg()[0]:.1f})")
    steps_per = steps / len(rows)
    source = "the sample"
    from sas_pipe.artifacts.evaluation import (
        EVALUATE_DIR,
        EVALUATION_FILE,
        OTHER_ROLE,
        REPLAY_ROLE,
    )

    ev = args.run_dir / EVALUATE_DIR / EVALUATION_FILE
    if ev.is_file():
        t = pl.read_parquet(ev).filter(pl.col("role") != REPLAY_ROLE)
        if t.filter(pl.col("role") == OTHER_ROLE).height:
            steps_per = float(t["steps"].mean())
            source = f"{ev} ({t.height} rollouts, {t['success'].mean():.0%} successes)"
            print(f"that evaluation: {t.height} policy rollouts, {int(t['steps'].sum())} steps, "
                  f"{t['wall_s'].sum():.0f} s of rollout wall time = "
                  f"{t['wall_s'].sum() / args.workers / 60:.1f} min with {args.workers} "
                  f"workers at the load it ran under; {t['wall_s'].mean():.2f} s wall per "
                  "rollout")
    n = args.spaces * args.segments * args.starts
    total = n * steps_per * ms_step / 1e3 / args.workers
    print(f"steps per rollout: {steps_per:.0f} (from {source})")
    print(f"cost per rollout: {steps_per * ms_step / 1e3:.2f} s CPU")
    print(f"projected: {args.spaces} spaces x {args.segments} segments x {args.starts} starts = "
          f"{n} rollouts with {args.workers} workers: {total / 60:.1f} min "
          f"(target 30 min: {'met' if total < 1800 else 'NOT met'})")


if __name__ == "__main__":
    main()

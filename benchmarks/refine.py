"""Rollouts per minute of `sas-pipe refine`'s episodes with 1 and 2 workers, in one run.

    python benchmarks/refine.py RUN_DIR [--segment turn] [--episodes 16] [--workers 1 2]

RUN_DIR needs a selection and held-out logs in RUN_DIR/evaluate/logs. The same `--episodes`
explored episodes (the chosen space's fitted policy plus refine's exploration noise, seed 0,
from the held-out starts in turn) run through the engine exactly as refine runs a round
(`sas_pipe.refine.episode.run_episode` tasks, sorted by log), once per worker count, each on a
fresh engine (worker start-up included: refine pays it once per invocation). Prints wall
time, rollouts per minute, the CPU seconds of this process and its children, and the speed-up
of the last worker count over the first. Also checks that every count gave the same results.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])
# One thread per library, set before numpy, polars or the simulator load: a figure is one
# core's, and two runs side by side do not compete inside each other's thread pools.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "POLARS_MAX_THREADS",
             "RAYON_NUM_THREADS"):
    os.environ[_var] = "1"


def _cpu() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def main() -> None:
    import numpy as np

    from sas_pipe.engine import EngineConfig, run_tasks
    from sas_pipe.evaluate.config import EvaluateConfig
    from sas_pipe.evaluate.stage import compared, start_logs
    from sas_pipe.refine.config import RefineConfig
    from sas_pipe.refine.episode import EpisodeTask, run_episode
    from sas_pipe.refine.learner import explore
    from sas_pipe.refine.stage import exploration_sigma, select_config, training_tables
    from sas_pipe.select.outputs import load_fits, load_selection, load_summary

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--segment", default="turn")
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    summary = load_summary(args.run_dir)
    scfg = select_config(summary)
    _, name, _ = compared(load_selection(args.run_dir), args.segment, ("chosen",))[0]
    fit = load_fits(args.run_dir)[(args.segment, name)]
    fit_ids = {Path(f).stem for f in summary["files"]}
    starts = [p for p, _ in start_logs(args.run_dir, EvaluateConfig(heldout_demos=0),
                                       EngineConfig(progress=False), None, fit_ids)]
    sigma = exploration_sigma(training_tables(args.run_dir, scfg, summary), args.segment, fit,
                              RefineConfig().explore)
    params = explore(fit.w_policy, sigma, args.episodes, np.random.default_rng(0))
    tasks = sorted((EpisodeTask(str(starts[i % len(starts)]), args.segment, fit, params[i],
                                RefineConfig().horizon_factor) for i in range(args.episodes)),
                   key=lambda t: t.log)
    print(f"{args.episodes} episodes of {args.segment}/{name} from {len(starts)} held-out "
          f"starts; load average before: {os.getloadavg()[0]:.2f}")
    rates, outcomes = [], []
    for w in args.workers:
        c0, t0 = _cpu(), time.perf_counter()
        outs = run_tasks(run_episode, tasks, EngineConfig(workers=w, progress=False))
        wall, cpu = time.perf_counter() - t0, _cpu() - c0
        bad = [o.error for o in outs if not o.ok]
        if bad:
            raise SystemExit(f"error: {len(bad)} episode(s) failed: {bad[0]}")
        steps = sum(o.result.steps for o in outs)
        outcomes.append([(o.result.success, o.result.steps) for o in outs])
        rates.append(60 * len(tasks) / wall)
        print(f"workers {w}: {wall:.1f} s wall, {rates[-1]:.1f} rollouts/min, {cpu:.1f} s CPU "
              f"({steps} control steps, {1e3 * cpu / steps:.1f} ms CPU a step), load average "
              f"after {os.getloadavg()[0]:.2f}")
    print("same results with every worker count:", all(o == outcomes[0] for o in outcomes))
    if len(rates) > 1:
        print(f"speed-up {args.workers[-1]} vs {args.workers[0]} worker(s): "
              f"{rates[-1] / rates[0]:.2f}x")


if __name__ == "__main__":
    main()

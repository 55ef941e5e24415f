"""Why every explored sample runs from every start: PoWER on the tests' 1-D reaching task.

    python benchmarks/refine_start_sharing.py [--seeds 10] [--batches 5]

The task of tests/refine/test_learner.py (x_{t+1} = x_t + theta . [x_t, 1], goal |x| < 0.05,
-1 a step, +1000 at the goal, 20 steps, 8 starts), from theta = [-0.5, 0], which succeeds from
every start. Three ways to spend a batch of 8 explored samples, each with the same PoWER update
(`learner.power_update`, exploration sigma 0.1):

- shared: every sample runs from every start, its return the mean over them (refine's loop,
  `loop.run_curves`), weights = return - lowest possible, the best 6 of every batch so far
  plus the earlier thetas;
- one start, raw: each sample runs from one start (the starts in turn), weights = its return -
  lowest possible, the best 6 of every sample so far;
- one start, baseline: each sample from one start, weight = its improvement over theta's return
  from that start, the batch's samples only.

Prints, averaged over the seeds, the success rate and mean return of theta over the 8 starts
before and after the batches.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path[0] = str(Path(__file__).resolve().parents[1])


def main() -> None:
    from sas_pipe.refine.learner import explore, power_update, shifted_weight
    from sas_pipe.refine.loop import CurveSpec, Request, RoundStore, run_curves
    from sas_pipe.testing.toy_tasks import HORIZON, STARTS, goal_episodes

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--batches", type=int, default=5)
    args = ap.parse_args()
    theta0, sigma, k, n_best = np.array([[-0.5], [0.0]]), np.full((2, 1), 0.1), 8, 6
    n = len(STARTS)

    def evaluate(theta):
        res = goal_episodes([Request(0, theta, s, -1) for s in range(n)])
        return np.mean([r.success for r in res]), np.mean([r.ret for r in res]), res

    def one_start(seed: int, baseline: bool):
        rng = np.random.default_rng(seed)
        theta, pool_p, pool_w, episode = theta0.copy(), [], [], 0
        for _ in range(args.batches):
            _, _, base = evaluate(theta)
            params = explore(theta, sigma, k, rng)
            ws = []
            for p in params:
                s = episode % n
                episode += 1
                r = goal_episodes([Request(0, p, s, 0)])[0]
                ws.append(max(0.0, r.ret - base[s].ret) if baseline
                          else shifted_weight(r.ret, -HORIZON))
            if baseline:
                theta = power_update(theta, params, ws, k)
            else:
                pool_p += list(params)
                pool_w += ws
                theta = power_update(theta, np.stack(pool_p), pool_w, n_best)
        return theta

    rows = {"shared": [], "one start, raw": [], "one start, baseline": []}
    first = evaluate(theta0)
    for seed in range(args.seeds):
        spec = CurveSpec(("goal", "linear", "fitted"), theta0, sigma, n)
        rounds = run_curves([spec], args.batches, k, n_best, seed, goal_episodes, RoundStore())
        rows["shared"].append(evaluate(rounds[0][-1].theta)[:2])
        rows["one start, raw"].append(evaluate(one_start(seed, False))[:2])
        rows["one start, baseline"].append(evaluate(one_start(seed, True))[:2])
    print(f"before: success {first[0]:.3f}, mean return {first[1]:.1f}")
    print("| variant | success after | mean return after |")
    print("| --- | --- | --- |")
    for name, vals in rows.items():
        v = np.array(vals)
        print(f"| {name} | {v[:, 0].mean():.3f} (min {v[:, 0].min():.3f}) | "
              f"{v[:, 1].mean():.1f} |")


if __name__ == "__main__":
    main()

"""How much does a closed-loop rollout's outcome depend on the last bits of the policy's weights?

    python benchmarks/rollout_sensitivity.py RUN_DIR [--segment approach] [--space chosen]
                                             [--eps 0 1e-15 1e-12 1e-9 1e-6] [--draws 4]
                                             [--starts 3] [--workers 2] [--round FILE.npz]

Runs the space's fitted policy (fits.parquet) from the first `--starts` held-out starts of
RUN/evaluate/logs, `--draws` times for every relative perturbation eps of its weights:
w * (1 + eps * z), z ~ N(0, 1) per weight (seed 0; eps = 0 runs the weights unchanged, so its
draws check that a rollout repeats). Each rollout is refine's episode (evaluate's rollout,
through the engine). `--round` takes the weights instead from one of refine's stored rounds
(RUN/refine/parts/<segment>__<space>__<start>/round_NNNN.npz: its theta, in the same space's
basis). Prints, per eps and start, the successes and the spread of the returns.
If the outcome changes at eps = 1e-15, a policy's success from a start is a property of its
exact bits, not of the policy: a search that keeps the best sample it ran (refine at
--n-best 1) can then climb a curve over fixed starts that says little about new ones.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])
from benchmarks import _one_thread  # noqa: F401  (one thread per library, before numpy)


def main() -> None:
    import numpy as np

    from sas_pipe.engine import EngineConfig
    from sas_pipe.evaluate.stage import compared
    from sas_pipe.refine.config import RefineConfig
    from sas_pipe.refine.episode import EpisodeTask, run_in_log_order
    from sas_pipe.select.outputs import load_fits, load_selection

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--segment", default="approach")
    ap.add_argument("--space", default="chosen")
    ap.add_argument("--eps", type=float, nargs="+", default=[0, 1e-15, 1e-12, 1e-9, 1e-6])
    ap.add_argument("--draws", type=int, default=4)
    ap.add_argument("--starts", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--round", type=Path, help="a stored refine round: run its theta")
    args = ap.parse_args()
    _, name, _ = compared(load_selection(args.run_dir), args.segment, (args.space,))[0]
    fit = load_fits(args.run_dir)[(args.segment, name)]
    if args.round is not None:
        fit = dataclasses.replace(fit, w_policy=np.load(args.round)["theta"])
    starts = sorted((args.run_dir / "evaluate" / "logs").glob("*.mcap"))[:args.starts]
    if not starts:
        raise SystemExit(f"error: no held-out logs in {args.run_dir}/evaluate/logs")
    rng = np.random.default_rng(0)
    tasks, keys = [], []
    for eps in args.eps:
        for d in range(args.draws):
            w = fit.w_policy * (1.0 + eps * rng.standard_normal(fit.w_policy.shape))
            for s in starts:
                tasks.append(EpisodeTask(str(s), args.segment, fit, w,
                                         RefineConfig().horizon_factor))
                keys.append((eps, s.stem))
    outs = run_in_log_order(tasks, EngineConfig(workers=args.workers, progress=False))
    bad = [o.error for o in outs if not o.ok]
    if bad:
        raise SystemExit(f"error: {len(bad)} episode(s) failed: {bad[0]}")
    got: dict[tuple, list] = {}
    for key, o in zip(keys, outs):
        got.setdefault(key, []).append((o.result.success, o.result.steps,
                                            o.result.residual))
    print(f"{args.segment}/{name} ({args.space}), weights "
          f"{args.round if args.round else 'fitted'}, {args.draws} draws per eps, starts "
          f"{', '.join(s.stem for s in starts)}")
    print("| eps | start | successes | steps (min-max) | residual (min-max) |\n"
          "| --- | --- | --- | --- | --- |")
    for eps in args.eps:
        for s in starts:
            r = got[(eps, s.stem)]
            steps, res = [x[1] for x in r], [x[2] for x in r]
            print(f"| {eps:g} | {s.stem} | {sum(x[0] for x in r)}/{len(r)} | "
                  f"{min(steps)}-{max(steps)} | {min(res):.4g}-{max(res):.4g} |")


if __name__ == "__main__":
    main()

"""Do refined policies still succeed from starts the learner never ran? One run.

    python benchmarks/refine_generalise.py RUN_DIR [--starts 10] [--first-seed 100]
                                           [--scratch DIR] [--workers 2]

refine learns from a fixed set of held-out starts and reports its curve over the same ones
(docs/refine.md, "Starts"): a policy can climb that curve by fitting those few states. This
runs every curve of RUN/refine/weights.parquet twice from `--starts` other segment starts,
demonstrations recorded with the run's record config at seeds from `--first-seed` on (into
`--scratch`, default RUN/refine/generalise, a scratch run directory holding a copy of the
run's manifest, so RUN/evaluate/logs and refine's own start pool are untouched): once with the
curve's first policy (theta_0, the fitted or zero weights, read from its stored round 0) and
once with its last (the refined weights). Each episode is refine's own
(`sas_pipe.refine.episode.run_episode`, through the engine). Prints, per curve, the success
rate over the refine starts (first -> last, from curves.parquet) and over the new starts
(theta_0 -> refined).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])
from benchmarks import _one_thread  # noqa: F401  (one thread per library, before numpy)


def main() -> None:
    import numpy as np
    import polars as pl

    from sas_pipe.engine import EngineConfig
    from sas_pipe.evaluate.stage import record_heldout
    from sas_pipe.refine import outputs as O
    from sas_pipe.refine.episode import EpisodeTask, run_in_log_order
    from sas_pipe.refine.stage import load_curves
    from sas_pipe.refine.store import PARTS_DIR
    from sas_pipe.select.outputs import load_summary

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--starts", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=100)
    ap.add_argument("--scratch", type=Path)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    run = args.run_dir
    manifest = json.loads((run / "manifest.json").read_text())
    refined = manifest["stages"]["refine"]
    horizon = refined["config"]["horizon_factor"]
    scratch = args.scratch or run / O.REFINE_DIR / "generalise"
    scratch.mkdir(parents=True, exist_ok=True)
    shutil.copy(run / "manifest.json", scratch / "manifest.json")
    engine = EngineConfig(workers=args.workers, progress=False)
    logs = record_heldout(scratch, args.starts, args.first_seed, engine)
    used = set(refined["starts"]) | {Path(f).stem for f in load_summary(run)["files"]}
    if used & {p.stem for p in logs}:
        raise SystemExit("error: --first-seed overlaps the refine starts or the training logs")
    curves = load_curves(run)
    weights = O.load_weights(run)
    parts = run / O.REFINE_DIR / PARTS_DIR
    tasks, keys = [], []
    for (seg, space, start), fit in sorted(weights.items()):
        theta0 = np.load(parts / f"{seg}__{space}__{start}" / "round_0000.npz")["theta"]
        for which, w in (("first", theta0), ("last", fit.w_policy)):
            for log in logs:
                tasks.append(EpisodeTask(str(log), seg, fit, w, horizon))
                keys.append((seg, space, start, which))
    outs = run_in_log_order(tasks, engine, "generalise")
    bad = [o.error for o in outs if not o.ok]
    if bad:
        raise SystemExit(f"error: {len(bad)} episode(s) failed: {bad[0]}")
    won: dict[tuple, list[bool]] = {}
    for key, o in zip(keys, outs):
        won.setdefault(key, []).append(o.result.success)
    print(f"{len(logs)} new starts: {', '.join(p.stem for p in logs)}")
    print("| segment | space | start | refine starts: first -> last | new starts: theta_0 -> "
          "refined |\n| --- | --- | --- | --- | --- |")
    for (seg, space, start), fit in sorted(weights.items()):
        c = curves.filter((pl.col("segment") == seg) & (pl.col("space") == space)
                          & (pl.col("start") == start)).sort("batch")
        first, last = (np.mean(won[(seg, space, start, w)]) for w in ("first", "last"))
        print(f"| {seg} | {space} ({fit.abstraction}) | {start} | "
              f"{c['success_rate'][0]:.2f} -> {c['success_rate'][-1]:.2f} | "
              f"{first:.2f} -> {last:.2f} |")


if __name__ == "__main__":
    main()

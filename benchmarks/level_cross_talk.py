"""How much do a fitted policy's commands move when one of its own levels moves a little?

    python benchmarks/level_cross_talk.py RUN_DIR --segment grasp --level m.arm.gripper
        [--delta -0.005] [--spaces A,B] [--above 0.069]

At every training state of the segment (its first sample left out: the level held from the
skill before), the fitted increments policy is evaluated twice: as demonstrated, and with the
level `--level` moved by `--delta` (the rest of the state unchanged). Printed per space and
per action: the median |change of the action| over those states, divided by the demonstrated
action's RMS there. `--above V` keeps only states whose level is above V (e.g. the gripper
open: 0.069 of its 0.07 m open set-point). A ratio well above 1 means the policy reads
something else than "how far is this level from where it should be" from that level, e.g.
which phase the demonstrator is in: a small drift of the level then changes every command.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])

import numpy as np
import polars as pl

from sas_pipe.select.outputs import load_fits, load_selection, load_summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--segment", required=True)
    ap.add_argument("--level", required=True)
    ap.add_argument("--delta", type=float, default=-0.005)
    ap.add_argument("--spaces", default="")
    ap.add_argument("--above", type=float, default=None)
    args = ap.parse_args()
    run = args.run_dir
    fits = load_fits(run)
    sel = load_selection(run).filter(
        (pl.col("segment") == args.segment) & pl.col("eligible")).sort("rank")
    spaces = args.spaces.split(",") if args.spaces else sel["abstraction"].to_list()
    tables = [pl.read_parquet(run / "features" / f).filter(
        pl.col("segment") == args.segment).sort("step") for f in load_summary(run)["files"]]
    print(f"run {run}, segment {args.segment}: {args.level} moved by {args.delta:+g}"
          + (f", states with it above {args.above}" if args.above is not None else ""))
    print("| space | states | median abs change of each action / its demonstrated RMS |")
    print("| --- | ---: | --- |")
    for space in spaces:
        fit = fits[(args.segment, space)]
        cols, acts = list(fit.pi_basis.columns), list(fit.motor_columns)
        if args.level not in cols:
            print(f"| {space} | - | {args.level} is not in its state |")
            continue
        j = cols.index(args.level)
        X = np.concatenate([t.select(cols).cast(pl.Float64).to_numpy()[1:] for t in tables])
        A = np.concatenate([t.select(acts).cast(pl.Float64).to_numpy()[1:] for t in tables])
        keep = X[:, j] > args.above if args.above is not None else np.ones(len(X), bool)
        X, A = X[keep], A[keep]
        Y = X.copy()
        Y[:, j] += args.delta
        change = (fit.pi_basis.dense(Y) - fit.pi_basis.dense(X)) @ fit.w_policy
        ratio = np.median(np.abs(change), axis=0) / np.sqrt(np.mean(A ** 2, axis=0))
        print(f"| {space} | {len(X)} | "
              + ", ".join(f"{a.split('.')[-1]} {r:.2f}" for a, r in zip(acts, ratio)) + " |")


if __name__ == "__main__":
    main()

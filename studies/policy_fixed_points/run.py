"""Does a fitted increments policy pull its own command levels back to the demonstrated ones?

    python studies/policy_fixed_points/run.py RUN_DIR [--segments a,b] [--offset 0.05]
        [--stride 3] [--iterations 30]

With `actions = "increment"` the policy's state holds its own levels m, and each step it sets
m <- clip(m + a(s, m)). Hold the sensors s and every other level at a demonstrated state and
iterate that map on one level alone: it is a 1-D map whose attracting points are where the
policy, left to itself, takes that level. Per fitted space, over the segment's training
states (every `--stride`-th sample of each demonstration, the first sample left out: the
level there is the one held from the skill before):

- **holds**: started at the demonstrated level, the iterated level ends within `offset` x
  (hi - lo) of the level the demonstrator sent next (the map's attractor is the demonstrated
  level);
- **returns**: started `offset` x (hi - lo) above and below it, the level ends within half
  that of where the unperturbed start ends, from both sides (the attractor has a basin wider
  than the offset: the 2 % command noise of the demonstrations is 0.02 x the limit);
- the share of states where every level of the program holds and returns.

If the closed-loop failures come from the policy's feedback on its own levels, the share of
states whose levels return should predict each space's closed-loop success
(RUN/evaluate/evaluation.parquet, every eligible space from the held-out starts: `sas-pipe
evaluate RUN --spaces all`); the script prints both and their Spearman correlation per segment
and over all pairs. Absolute-command fits (m not in the state) have no such feedback and are
skipped.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import numpy as np
import polars as pl
from scipy.stats import spearmanr

from sas_pipe.artifacts.selection import load_fits, load_selection, load_summary
from sas_pipe.robot.spangle.actuate import column_ranges
from sas_pipe.robot.spangle.constants import SEGMENTS


def training_states(run: Path, segment: str, columns: list[str], stride: int
                    ) -> tuple[np.ndarray, list[np.ndarray]]:
    """(states (n, len(columns)), per level column: the level sent next) over the training
    tables, every stride-th sample from the second on (nulls as NaN)."""
    rows, nxt = [], []
    for name in load_summary(run)["files"]:
        df = pl.read_parquet(run / "features" / name).filter(
            pl.col("segment") == segment).sort("step")
        if df.height < 3:
            continue
        X = df.select(columns).cast(pl.Float64).to_numpy()
        idx = np.arange(1, df.height - 1, stride)
        rows.append(X[idx])
        nxt.append(X[idx + 1])
    return np.concatenate(rows), np.concatenate(nxt)


def iterate_level(fit, X: np.ndarray, j: int, k: int, start: np.ndarray, lo: float, hi: float,
                  iterations: int) -> np.ndarray:
    """Iterate u <- clip(u + a_k(x with column j = u)) from `start`, every row of X at once."""
    Y = X.copy()
    u = np.clip(start, lo, hi)
    for _ in range(iterations):
        Y[:, j] = u
        a = np.nan_to_num((fit.pi_basis.dense(Y) @ fit.w_policy)[:, k], nan=0.0)
        u = np.clip(u + a, lo, hi)
    return u


def level_feedback(run: Path, fit, offset: float, stride: int, iterations: int) -> dict:
    cols = list(fit.pi_basis.columns)
    X, X_next = training_states(run, fit.segment, cols, stride)
    levels = [c.replace("a.", "m.", 1) for c in fit.motor_columns]
    lo, hi = column_ranges(fit.motor, levels)
    holds_all = np.ones(len(X), bool)
    returns_all = np.ones(len(X), bool)
    per_level = {}
    for k, col in enumerate(levels):
        j = cols.index(col)
        d = offset * (hi[k] - lo[k])
        m, target = X[:, j], X_next[:, j]
        end0 = iterate_level(fit, X, j, k, m, lo[k], hi[k], iterations)
        up = iterate_level(fit, X, j, k, m + d, lo[k], hi[k], iterations)
        dn = iterate_level(fit, X, j, k, m - d, lo[k], hi[k], iterations)
        holds = np.abs(end0 - target) < d
        returns = (np.abs(up - end0) < d / 2) & (np.abs(dn - end0) < d / 2)
        per_level[col] = (float(holds.mean()), float(returns.mean()))
        holds_all &= holds
        returns_all &= returns
    return {"states": len(X), "holds": float(holds_all.mean()),
            "returns": float((holds_all & returns_all).mean()), "per_level": per_level}


def closed_loop(run: Path) -> dict[tuple[str, str], tuple[int, int]]:
    path = run / "evaluate" / "evaluation.parquet"
    if not path.exists():
        return {}
    ev = pl.read_parquet(path).filter(pl.col("role") != "replay")
    out = ev.group_by("segment", "abstraction").agg(
        pl.col("success").sum().alias("s"), pl.len().alias("n"))
    return {(r["segment"], r["abstraction"]): (int(r["s"]), int(r["n"]))
            for r in out.iter_rows(named=True)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--segments", default=",".join(SEGMENTS))
    ap.add_argument("--offset", type=float, default=0.05)
    ap.add_argument("--stride", type=int, default=3)
    ap.add_argument("--iterations", type=int, default=30)
    args = ap.parse_args()
    run = args.run_dir
    fits = load_fits(run)
    sel = load_selection(run)
    outcome = closed_loop(run)
    pooled_x, pooled_y = [], []
    print(f"run {run}: offset {args.offset} x range, every {args.stride}th training state, "
          f"{args.iterations} iterations of one level at a time")
    for segment in args.segments.split(","):
        rows = sel.filter((pl.col("segment") == segment) & pl.col("eligible")).sort("rank")
        print(f"\n== {segment}")
        print("| rank | space | states | holds | holds and returns | per level (holds / returns) "
              "| closed loop |")
        print("| ---: | --- | ---: | ---: | ---: | --- | --- |")
        xs, ys = [], []
        for r in rows.iter_rows(named=True):
            fit = fits[(segment, r["abstraction"])]
            if not any(c.startswith("m.") for c in fit.pi_basis.columns):
                print(f"| {r['rank']} | {r['abstraction']} | absolute commands: skipped |")
                continue
            res = level_feedback(run, fit, args.offset, args.stride, args.iterations)
            levels = ", ".join(f"{c.split('.')[-1]} {h:.2f}/{t:.2f}"
                               for c, (h, t) in res["per_level"].items())
            s, n = outcome.get((segment, r["abstraction"]), (None, None))
            cl = "-" if s is None else f"{s}/{n}"
            print(f"| {r['rank']} | {r['abstraction']} | {res['states']} | {res['holds']:.2f} | "
                  f"{res['returns']:.2f} | {levels} | {cl} |", flush=True)
            if s is not None:
                xs.append(res["returns"])
                ys.append(s / n)
        pooled_x += xs
        pooled_y += ys
        if len(set(ys)) > 1 and len(set(xs)) > 1:
            rho, p = spearmanr(xs, ys)
            print(f"Spearman (holds and returns vs closed-loop success), {len(xs)} spaces: "
                  f"{rho:+.2f} (p = {p:.3f})")
        else:
            print("Spearman: n/a (every space scored the same on one side)")
    if len(pooled_x) > 2:
        rho, p = spearmanr(pooled_x, pooled_y)
        print(f"\npooled over {len(pooled_x)} (segment, space) pairs: Spearman {rho:+.2f} "
              f"(p = {p:.2g})")


if __name__ == "__main__":
    main()

"""Does an approach space's state tell the rollout's end from the approach goal?

    python benchmarks/approach_end_ambiguity.py RUN [--spaces all] [--demos 10]

RUN: a run with a selection and held-out logs in RUN/evaluate/logs (one `sas-pipe evaluate`
has run on). The approach policies end near the door but turned off its normal and off the
hub's line (docs/evaluate.md). Two causes predict different things:

- the state cannot see the error (e.g. a blob's image position is the same with the base
  shifted sideways and turned back toward the door): then the rollout's end state lies among
  the demonstrations' end states, as close to the nearest of them as the demonstrations' ends
  are to one another;
- the state does show the error and the policy does not act on it: then the end state lies
  farther from every demonstration's end than they lie from one another.

For each space, from the first --demos held-out starts, evaluate's own rollout
(`rollout.rollout`, horizon 1.5x the demonstrated length) with an observer reading the true
base pose. Printed per space: successes; the median end errors (ex = x_goal - x along the
door normal, ey = y_goal - y, heading off the normal), and the distance of the end state to the
nearest training demonstration's end state (the last approach row of each feature table), the
state's sensor columns scaled by their declared ranges to [0, 1] (a null at -0.5, as
closed_loop_diagnosis.py), beside the same distance of each training end to the other training
ends (leave one out): the ratio "end / LOO" near 1 or below means the state at the end looks
like a demonstrated end. (The blob features are quantised to pixels, so several training ends
can share a value and the LOO distance is small; --columns compares per column with the ends'
median deviation instead, which ties do not deflate.) Also the same with the motor levels (m columns) included, and with
--columns each sensor column's offset at the end beside the training ends' own spread.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])

import numpy as np
import polars as pl
from scipy.spatial import cKDTree

from benchmarks.closed_loop_diagnosis import (
    Observer,
    pick_spaces,
    state_matrix,
    training_segments,
)
from sas_pipe.evaluate.rollout import rollout
from sas_pipe.evaluate.stage import load_start_log
from sas_pipe.select.outputs import load_fits, load_selection, load_summary
from sas_pipe.select.tables import read_spec


def end_rows(demos: list[pl.DataFrame]) -> list[dict]:
    return [d.row(-1, named=True) for d in demos]


def loo_nearest(S: np.ndarray) -> np.ndarray:
    """Each row's distance to the nearest other row."""
    d, _ = cKDTree(S).query(S, k=2)
    return d[:, 1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--spaces", default="all")
    ap.add_argument("--demos", type=int, default=10)
    ap.add_argument("--columns", action="store_true",
                    help="also print, per sensor column, the end's offset from the ends")
    args = ap.parse_args()
    run = args.run_dir
    sel, fits = load_selection(run), load_fits(run)
    declared = read_spec(run / "features" / load_summary(run)["files"][0]).range_map
    logs = sorted((run / "evaluate" / "logs").glob("*.mcap"))[: args.demos]
    ends = end_rows(training_segments(run, "approach"))
    print(f"run {run}: {len(ends)} training approach ends, {len(logs)} held-out starts")
    print("| space | successes | median end ex / ey / heading (m, m, rad) | sensors: end to "
          "nearest training end, median (LOO median) | ratio | with levels: median (LOO) | "
          "ratio |")
    print("| --- | ---: | --- | --- | ---: | --- | ---: |")
    for _, name in pick_spaces(sel, "approach", args.spaces):
        fit = fits[("approach", name)]
        full = list(fit.basis.columns)
        sensors = [c for c in full if not c.startswith("m.")]
        rows, succ, errs = [], 0, []
        for lp in logs:
            log, track = load_start_log(str(lp))
            obs = Observer("approach")
            res = rollout(log, track, "approach", fit, horizon_factor=1.5, observer=obs)
            succ += bool(res.success)
            # the state the policy saw last (the goal test stops before a step's features)
            rows.append(res.features[-1])
            e = obs.rows[-1]
            errs.append((e["ex"], e["ey"], e["eh"]))
        errs_a = np.abs(np.array(errs))
        cells = []
        for cols in (sensors, full):
            rng = tuple(declared[c] for c in cols)
            T = state_matrix(ends, cols, rng)
            R = state_matrix(rows, cols, rng)
            d_end = cKDTree(T).query(R)[0]
            d_loo = loo_nearest(T)
            med, loo = float(np.median(d_end)), float(np.median(d_loo))
            cells += [f"{med:.3f} ({loo:.3f})", f"{med / loo:.1f}" if loo > 0 else "inf"]
        if args.columns:
            # per sensor column: the end's median |offset| from the training ends' median,
            # beside the training ends' own spread (median |x - median|), both / range
            rng = tuple(declared[c] for c in sensors)
            T, R = state_matrix(ends, sensors, rng), state_matrix(rows, sensors, rng)
            mid = np.median(T, axis=0)
            off = np.median(np.abs(R - mid), axis=0)
            spread = np.median(np.abs(T - mid), axis=0)
            print(f"  {name} per column, |end - training ends' median| / range (training "
                  "ends' own median |deviation|): " + ", ".join(
                      f"{c} {o:.4f} ({sp:.4f})" for c, o, sp in zip(sensors, off, spread)))
        med_e = np.median(np.array(errs), axis=0)
        print(f"| {name} | {succ}/{len(logs)} | {med_e[0]:+.3f} / {med_e[1]:+.3f} / "
              f"{med_e[2]:+.3f} (|.| {np.median(errs_a[:, 0]):.3f} / "
              f"{np.median(errs_a[:, 1]):.3f} / {np.median(errs_a[:, 2]):.3f}) | "
              + " | ".join(cells) + " |")
        sys.stdout.flush()


if __name__ == "__main__":
    main()

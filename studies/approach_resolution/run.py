"""Can an approach space's sensors tell the goal from just short of it? The base's distance to
the approach goal and its heading, predicted from each space's sensor features near the end of
the approach, on demonstrations the prediction was not fitted on.

    python studies/approach_resolution/run.py RUN_DIR [--window 0.05] [--ridge 1e-6]

RUN_DIR: a run with training logs (RUN/logs), feature tables and a selection. For every training
log the true base pose per control step comes from its /tf (`DemoTrack`) and the approach goal
from the simulator restored at the approach's start (`Demonstrator.approach_goal`, the same
point the goal test uses); ex = x_goal - x and the heading off the door normal are computed for
every approach row of its feature table with |ex| < --window. For each eligible approach space,
ex and the heading are regressed on the space's sensor columns (scaled by their declared ranges;
a null put at 0), linear and with their pairwise products and squares (select's `quadratic`
basis), by ridge least squares leaving one demonstration out; the held-out RMS and p90 of the
error are printed beside the goal test's tolerances (4 mm, 0.03 rad).

A space whose held-out error is several times the tolerance cannot see, from its state alone,
whether the base has reached the goal box: any policy in it stops at the goal only by chance
(its motor levels add nothing about the base's position). A space whose error is well inside
the tolerance can, and its failures are the policy's.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import numpy as np
import polars as pl


def load_start_log(path: str | Path):
    """A log's saved start states and its demonstrated track, as evaluate reads them."""
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.startstate import read_demo_log

    log = read_demo_log(path)
    n = max(s.last_step for s in log.spans.values()) + 1
    return log, read_track(log.path, log.record_config().control_rate_hz, n)

def goal_rows(run: Path, window: float):
    """Per training log: (demo_id, rows of the approach with |ex| < window, ex, heading)."""
    from sas_pipe.closedloop.startstate import restore_segment_start
    from sas_pipe.robot.spangle.robot import wrap_angle

    out = []
    for path in sorted((run / "logs").glob("*.mcap")):
        log, track = load_start_log(str(path))
        ep = restore_segment_start(log, "approach")
        try:
            x_goal, _ = ep.demo.approach_goal()
        finally:
            ep.close()
        df = pl.read_parquet(run / "features" / f"{path.stem}.parquet").filter(
            pl.col("segment") == "approach").sort("step")
        steps = df["step"].to_numpy()
        ex = x_goal - track.base_xyz[steps, 0]
        heading = np.array([wrap_angle(-y) for y in track.base_yaw[steps]])
        keep = np.abs(ex) < window
        out.append((path.stem, df.filter(pl.Series(keep)), ex[keep], heading[keep]))
    return out


def design(df: pl.DataFrame, cols: list[str], ranges, quadratic: bool) -> np.ndarray:
    """select's quadratic basis over `cols`; without `quadratic` only its scaled columns and
    its constant (the same scaling, so the two fits differ only in the products)."""
    from sas_pipe.model.basis import Basis

    D = Basis.quadratic(cols, ranges).dense(df.select(cols).cast(pl.Float64).to_numpy())
    return D if quadratic else np.concatenate([D[:, :len(cols)], D[:, -1:]], axis=1)


def lodo_errors(rows, cols, ranges, quadratic: bool, ridge: float) -> tuple[np.ndarray, ...]:
    """Held-out errors of ex and heading, leaving one demonstration out."""
    P = [design(df, cols, ranges, quadratic) for _, df, _, _ in rows]
    Y = [np.column_stack([ex, h]) for _, _, ex, h in rows]
    errs = []
    for k in range(len(rows)):
        A = np.concatenate([p for i, p in enumerate(P) if i != k])
        B = np.concatenate([y for i, y in enumerate(Y) if i != k])
        G = A.T @ A
        lam = ridge * np.trace(G) / G.shape[0]
        w = np.linalg.solve(G + lam * np.eye(G.shape[0]), A.T @ B)
        errs.append(P[k] @ w - Y[k])
    E = np.concatenate(errs)
    return E[:, 0], E[:, 1]


def main() -> None:
    from sas_pipe.artifacts.features import read_spec
    from sas_pipe.artifacts.selection import load_fits, load_selection, load_summary
    from sas_pipe.robot.spangle import task

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--window", type=float, default=0.05, help="rows with |ex| below (m)")
    ap.add_argument("--ridge", type=float, default=1e-6)
    args = ap.parse_args()
    run = args.run_dir
    rows = goal_rows(run, args.window)
    ranges = read_spec(run / "features" / load_summary(run)["files"][0]).range_map
    n = sum(len(ex) for _, _, ex, _ in rows)
    ex_all = np.concatenate([ex for _, _, ex, _ in rows])
    h_all = np.concatenate([h for _, _, _, h in rows])
    print(f"run {run}: {len(rows)} demonstrations, {n} approach rows with |ex| < "
          f"{args.window} m (ex spread there: sd {ex_all.std() * 1e3:.1f} mm; heading sd "
          f"{h_all.std():.4f} rad); tolerances {task.APPROACH_TOL_M * 1e3:.0f} mm, "
          f"{task.APPROACH_HEADING_TOL_RAD} rad; ridge {args.ridge:g}")
    print("| space (rank) | sensor columns | ex held-out RMS / p90 (mm): linear | quadratic | "
          "heading RMS / p90 (rad): linear | quadratic |")
    print("| --- | ---: | --- | --- | --- | --- |")
    sel = load_selection(run).filter((pl.col("segment") == "approach") & pl.col("eligible"))
    fits = load_fits(run)
    for name, rank in sel.sort("rank").select("abstraction", "rank").iter_rows():
        cols = [c for c in fits[("approach", name)].basis.columns if c.startswith("s.")]
        cells = []
        for quadratic in (False, True):
            e_x, e_h = lodo_errors(rows, cols, ranges, quadratic, args.ridge)
            cells.append((e_x, e_h))
        fx = " | ".join(f"{np.sqrt(np.mean(e ** 2)) * 1e3:.1f} / "
                        f"{np.quantile(np.abs(e), 0.9) * 1e3:.1f}" for e, _ in cells)
        fh = " | ".join(f"{np.sqrt(np.mean(e ** 2)):.4f} / {np.quantile(np.abs(e), 0.9):.4f}"
                        for _, e in cells)
        print(f"| {name} ({rank}) | {len(cols)} | {fx} | {fh} |", flush=True)


if __name__ == "__main__":
    main()

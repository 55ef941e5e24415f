"""Which of a policy's command levels break it closed loop? Rollouts in which some levels are
the demonstration's own and the rest the fitted policy's.

    python studies/demonstrated_levels/run.py RUN_DIR --segment grasp [--spaces chosen]
        [--levels "m.arm.gripper;m.arm.q2;m.arm.gripper+m.arm.q2"] [--first K] [--demos 10]
        [--first-frac 0,0.5,0.9]

Each rollout is evaluate's own (`rollout.rollout`, horizon 1.5x the demonstrated length) from a
held-out log's saved segment start (RUN/evaluate/logs, the first `--demos` by name), except that
after the policy sets its levels each step, the levels named in a `--levels` group are replaced
by the ones the demonstrator sent at the same step of that log (its motor program's level, read
by `DemoTrack.actions`; after the demonstration's last step, its last level). An empty group
(the default's first, "") is the plain policy. `--first K` replaces only the first K steps'
levels (every named level of the program when the group is "all"): does the policy hold the
demonstrated levels once it starts on them? `--first-frac F,...` hands over after the fraction F
of each log's demonstrated segment length instead (one row per F; with `--levels all` the
rollout follows the demonstration's path up to the hand-over, since the replay reproduces it,
and the policy then starts from a demonstrated state that far into the segment): is the
failure made early in the segment (success rises with F well before F = 1) or at its end? For
approach the row also gives the end state's median |ex|, |ey| and |heading| (m, m, rad).

A group whose replacement lifts the success rate names levels whose closed-loop behaviour is
(part of) why the policy fails; one that does not, a level that is not the cause.

`--absolute LEVELS` ('+'-joined m columns) runs the same rollouts with those levels set each
step by an absolute fit instead: the level the demonstrator sent, regressed on the fit's own
basis with every m column null (so on its sensor features alone: RBFs and the constant), by
ridge least squares over the segment's training rows (`--absolute-ridge`, relative to the mean
diagonal of Phi^T Phi, as select's). A level that succeeds there where the increments policy's
own fails could be commanded absolutely while the rest stay increments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import numpy as np
import polars as pl

from sas_pipe.artifacts.selection import load_fits, load_selection, load_summary
from sas_pipe.closedloop import rollout as R
from sas_pipe.closedloop.online import OnlineFeatures
from sas_pipe.robot.spangle.actuate import Actuator

ROLES = ("chosen", "runner_up", "worst")



def load_start_log(path: str | Path):
    """A log's saved start states and its demonstrated track, as evaluate reads them."""
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.startstate import read_demo_log

    log = read_demo_log(path)
    n = max(s.last_step for s in log.spans.values()) + 1
    return log, read_track(log.path, log.record_config().control_rate_hz, n)

def space_names(run: Path, segment: str, spec: str) -> list[str]:
    sel = load_selection(run).filter((pl.col("segment") == segment) & pl.col("eligible"))
    ranked = sel.sort("rank")["abstraction"].to_list()
    out = []
    for name in spec.split(","):
        if name in ROLES:
            out.append(ranked[{"chosen": 0, "runner_up": 1, "worst": -1}[name]])
        else:
            out.append(name)
    return out


def sensor_only(fit, X: np.ndarray) -> np.ndarray:
    """X with every m column null: the basis then reads the sensor features alone."""
    Y = np.array(X, float, copy=True)
    for j, c in enumerate(fit.basis.columns):
        if c.startswith("m."):
            Y[:, j] = np.nan
    return Y


def absolute_fit(run: Path, fit, columns: list[str], ridge: float) -> np.ndarray:
    """(n_basis, len(columns)) weights of the levels sent, on the sensor-only basis."""
    cols = list(fit.basis.columns)
    Phi, Y = [], []
    for name in load_summary(run)["files"]:
        df = pl.read_parquet(run / "features" / name).filter(
            pl.col("segment") == fit.segment).sort("step")
        if df.height < 2:
            continue
        X = df.select(cols).cast(pl.Float64).to_numpy()
        Phi.append(fit.basis.dense(sensor_only(fit, X[:-1])))
        Y.append(df.select(columns).cast(pl.Float64).to_numpy()[1:])   # the level sent next
    P, T = np.concatenate(Phi), np.concatenate(Y)
    A = P.T @ P
    lam = ridge * np.trace(A) / A.shape[0]
    return np.linalg.solve(A + lam * np.eye(A.shape[0]), P.T @ T)


def end_state(segment: str, out: dict):
    """An observer keeping the last visited state's approach errors in `out` (other segments:
    nothing)."""
    from sas_pipe.robot.spangle.robot import wrap_angle

    def observe(i, ep):
        if segment != "approach":
            return
        pos, yaw = ep.robot.base_pose()
        x_goal, y_goal = ep.demo.approach_goal()
        out.update(ex=x_goal - float(pos[0]), ey=y_goal - float(pos[1]),
                   heading=wrap_angle(-yaw))
    return observe


def run_with_levels(log, track, segment: str, fit, columns: list[str], first: int | None,
                    absolute: np.ndarray | None = None, observer=None):
    """One rollout; `columns` of the policy's levels replaced by the demonstration's, or, with
    `absolute` weights, by the absolute fit's output at the step's state."""
    levels = [c.replace("a.", "m.", 1) for c in fit.motor_columns]
    idx = list(range(len(levels))) if columns == ["all"] else [levels.index(c) for c in columns]
    span = log.spans[segment]
    _, demo = track.actions(fit.motor, span.first_step, span.last_step, levels)
    calls = [0]
    seen: list[dict] = []
    plain, plain_step = Actuator.next_levels, OnlineFeatures.step

    def step(self, i):
        data, phi = plain_step(self, i)
        seen.append(phi)
        return data, phi

    def next_levels(self, m, u):
        i = calls[0]
        calls[0] += 1
        out = plain(self, m, u)
        if idx and (first is None or i < first):
            if absolute is not None:
                x = np.array([[np.nan if seen[-1][c] is None else seen[-1][c]
                               for c in fit.basis.columns]])
                out[idx] = (fit.basis.dense(sensor_only(fit, x)) @ absolute)[0]
            else:
                # demo[i + 1] is the level in force after the demonstrator's command of step i
                out[idx] = demo[min(i + 1, len(demo) - 1)][idx]
        return np.clip(out, self.lo, self.hi)

    Actuator.next_levels = next_levels
    OnlineFeatures.step = step
    try:
        return R.rollout(log, track, segment, fit, horizon_factor=1.5, observer=observer)
    finally:
        Actuator.next_levels = plain
        OnlineFeatures.step = plain_step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--segment", required=True)
    ap.add_argument("--spaces", default="chosen")
    ap.add_argument("--levels", default=";m.arm.gripper",
                    help="';'-separated groups of '+'-joined m columns, or 'all'")
    ap.add_argument("--first", type=int, default=None)
    ap.add_argument("--first-frac", default="", help="','-separated fractions of each log's "
                    "segment length after which the policy takes over (instead of --first)")
    ap.add_argument("--demos", type=int, default=10)
    ap.add_argument("--absolute", default="", help="'+'-joined m columns set by an absolute fit")
    ap.add_argument("--absolute-ridge", type=float, default=1e-3)
    args = ap.parse_args()
    run = args.run_dir
    fits = load_fits(run)
    logs = sorted((run / "evaluate" / "logs").glob("*.mcap"))[:args.demos]
    if not logs:
        sys.exit(f"{run}/evaluate/logs holds no held-out logs (run sas-pipe evaluate first)")
    loaded = [load_start_log(str(p)) for p in logs]
    print(f"run {run}, segment {args.segment}, {len(logs)} held-out starts "
          f"({logs[0].stem} .. {logs[-1].stem}), levels replaced "
          + ("up to each F of --first-frac" if args.first_frac else
             "at every step" if args.first is None else f"in the first {args.first} steps"))
    print("| space | levels from the demonstration | successes | goal residuals |")
    print("| --- | --- | ---: | --- |")
    for space in space_names(run, args.segment, args.spaces):
        fit = fits[(args.segment, space)]
        if args.absolute:
            cols = args.absolute.split("+")
            w = absolute_fit(run, fit, cols, args.absolute_ridge)
            results = [run_with_levels(log, track, args.segment, fit, cols, args.first, w)
                       for log, track in loaded]
            ok = sum(r.success for r in results)
            res = " ".join(f"{r.residual:.2f}" for r in results)
            print(f"| {space} | {' + '.join(cols)} from an absolute fit on the sensors (ridge "
                  f"{args.absolute_ridge:g}) | {ok}/{len(results)} | {res} |", flush=True)
            continue
        if args.first_frac:
            cols = [c for c in args.levels.split("+") if c]
            for frac in (float(f) for f in args.first_frac.split(",")):
                results, ends = [], []
                for log, track in loaded:
                    first = round(frac * log.spans[args.segment].n_steps)
                    end: dict = {}
                    results.append(run_with_levels(log, track, args.segment, fit, cols, first,
                                                   observer=end_state(args.segment, end)))
                    ends.append(end)
                ok = sum(r.success for r in results)
                res = " ".join(f"{r.residual:.3f}" for r in results)
                where = ""
                if ends and ends[0]:
                    where = "; end median " + ", ".join(
                        f"|{k}| {np.median([abs(e[k]) for e in ends]):.4f}" for k in ends[0])
                print(f"| {space} | {' + '.join(cols)} for the first {frac:g} of the segment | "
                      f"{ok}/{len(results)} | {res}{where} |", flush=True)
            continue
        for group in args.levels.split(";"):
            cols = [c for c in group.split("+") if c]
            results = [run_with_levels(log, track, args.segment, fit, cols, args.first)
                       for log, track in loaded]
            ok = sum(r.success for r in results)
            res = " ".join(f"{r.residual:.2f}" for r in results)
            print(f"| {space} | {' + '.join(cols) or '(none: the policy)'} | "
                  f"{ok}/{len(results)} | {res} |", flush=True)


if __name__ == "__main__":
    main()

"""Which of a policy's command levels break it closed loop? Rollouts in which some levels are
the demonstration's own and the rest the fitted policy's.

    python benchmarks/demonstrated_levels.py RUN_DIR --segment grasp [--spaces chosen]
        [--levels "m.arm.gripper;m.arm.q2;m.arm.gripper+m.arm.q2"] [--first K] [--demos 10]

Each rollout is evaluate's own (`rollout.rollout`, horizon 1.5x the demonstrated length) from a
held-out log's saved segment start (RUN/evaluate/logs, the first `--demos` by name), except that
after the policy sets its levels each step, the levels named in a `--levels` group are replaced
by the ones the demonstrator sent at the same step of that log (its motor program's level, read
by `DemoTrack.actions`; after the demonstration's last step, its last level). An empty group
(the default's first, "") is the plain policy. `--first K` replaces only the first K steps'
levels (every named level of the program when the group is "all"): does the policy hold the
demonstrated levels once it starts on them?

A group whose replacement lifts the success rate names levels whose closed-loop behaviour is
(part of) why the policy fails; one that does not, a level that is not the cause.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])

import numpy as np
import polars as pl

from sas_pipe.evaluate import rollout as R
from sas_pipe.evaluate.actuate import Actuator
from sas_pipe.evaluate.stage import load_start_log
from sas_pipe.select.outputs import load_fits, load_selection

ROLES = ("chosen", "runner_up", "worst")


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


def run_with_levels(log, track, segment: str, fit, columns: list[str], first: int | None):
    """One rollout; `columns` of the policy's levels replaced by the demonstration's."""
    levels = [c.replace("a.", "m.", 1) for c in fit.motor_columns]
    idx = list(range(len(levels))) if columns == ["all"] else [levels.index(c) for c in columns]
    span = log.spans[segment]
    _, demo = track.actions(fit.motor, span.first_step, span.last_step, levels)
    calls = [0]
    plain = Actuator.next_levels

    def next_levels(self, m, u):
        i = calls[0]
        calls[0] += 1
        out = plain(self, m, u)
        if idx and (first is None or i < first):
            # demo[i + 1] is the level in force after the demonstrator's command of step i
            out[idx] = demo[min(i + 1, len(demo) - 1)][idx]
        return np.clip(out, self.lo, self.hi)

    Actuator.next_levels = next_levels
    try:
        return R.rollout(log, track, segment, fit, horizon_factor=1.5)
    finally:
        Actuator.next_levels = plain


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--segment", required=True)
    ap.add_argument("--spaces", default="chosen")
    ap.add_argument("--levels", default=";m.arm.gripper",
                    help="';'-separated groups of '+'-joined m columns, or 'all'")
    ap.add_argument("--first", type=int, default=None)
    ap.add_argument("--demos", type=int, default=10)
    args = ap.parse_args()
    run = args.run_dir
    fits = load_fits(run)
    logs = sorted((run / "evaluate" / "logs").glob("*.mcap"))[:args.demos]
    if not logs:
        sys.exit(f"{run}/evaluate/logs holds no held-out logs (run sas-pipe evaluate first)")
    loaded = [load_start_log(str(p)) for p in logs]
    print(f"run {run}, segment {args.segment}, {len(logs)} held-out starts "
          f"({logs[0].stem} .. {logs[-1].stem}), levels replaced "
          f"{'at every step' if args.first is None else f'in the first {args.first} steps'}")
    print("| space | levels from the demonstration | successes | goal residuals |")
    print("| --- | --- | ---: | --- |")
    for space in space_names(run, args.segment, args.spaces):
        fit = fits[(args.segment, space)]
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

"""Where a push rollout's failure lies: the door's angle, or letting go of it.

    python studies/push_misses/run.py RUN_DIR [--space chosen] [--starts 10]

The push goal (sas_pipe/robot/spangle/goals.py) has two parts: the door open to the pass angle, and
the fingertips TIP_CLEAR_M below the open panel's free edge (the robot has let go). A failed
rollout's residual is the sum of the two shortfalls, so it does not say which part failed.
This runs the space's fitted push policy (evaluate's own rollout, horizon 1.5x the
demonstrated length) from the first `--starts` held-out starts of RUN/evaluate/logs, with an
observer that reads the door angle and the fingertips' height above the let-go line at every
step, and prints per start: success, steps, the largest angle reached against the pass angle,
the first step the angle held it, the fingertips above the line at the end and their least
value while the door was at the pass angle, and how far the door moved over the rollout's last
quarter (still opening, or come to rest short of the pass angle?). Beside it, the same start's
demonstration: its logged push commands replayed open loop over all its logged steps (evaluate's
replay), with the largest angle it reached against the pass angle: how far past the threshold
the demonstrator pushed, the margin a fitted policy has to hit.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder
import os

# One thread per library, set before numpy, polars or the simulator load.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "POLARS_MAX_THREADS",
             "RAYON_NUM_THREADS"):
    os.environ[_var] = "1"



def load_start_log(path: str | Path):
    """A log's saved start states and its demonstrated track, as evaluate reads them."""
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.startstate import read_demo_log

    log = read_demo_log(path)
    n = max(s.last_step for s in log.spans.values()) + 1
    return log, read_track(log.path, log.record_config().control_rate_hz, n)

def main() -> None:
    from sas_pipe.artifacts.selection import compared, load_fits, load_selection
    from sas_pipe.closedloop.rollout import apply_logged_command, rollout
    from sas_pipe.closedloop.startstate import restore_segment_start
    from sas_pipe.robot.spangle import task

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--space", default="chosen")
    ap.add_argument("--starts", type=int, default=10)
    args = ap.parse_args()
    _, name, _ = compared(load_selection(args.run_dir), "push", (args.space,))[0]
    fit = load_fits(args.run_dir)[("push", name)]
    starts = sorted((args.run_dir / "evaluate" / "logs").glob("*.mcap"))[:args.starts]
    if not starts:
        raise SystemExit(f"error: no held-out logs in {args.run_dir}/evaluate/logs")
    print(f"push/{name} ({args.space}), fitted policy, {len(starts)} held-out starts")
    print("| start | success | steps / max | pass angle (rad) | largest angle - pass | first step "
          "at pass | end: angle short | end: tips above line (m) | least above while at pass | "
          "angle moved, last quarter (rad) | demonstrated: largest angle - pass |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for path in starts:
        log, track = load_start_log(str(path))
        seen: list[tuple[float, float]] = []

        def observe(i, ep, seen=seen):
            lay, angle = ep.world.layout, ep.world.door_angle()
            above = float(task.fingertip_point(ep.robot)[1]) - (task.free_edge_y(lay, angle)
                                                                - task.TIP_CLEAR_M)
            seen.append((angle - task.pass_angle(lay), above))
            observe.pass_angle = task.pass_angle(lay)

        res = rollout(log, track, "push", fit, observer=observe)
        span, ep = log.spans["push"], restore_segment_start(log, "push")
        try:
            demo_margin = -float("inf")
            for step in range(span.first_step, span.last_step + 1):
                apply_logged_command(ep, track, step)
                demo_margin = max(demo_margin,
                                  ep.world.door_angle() - task.pass_angle(ep.world.layout))
        finally:
            ep.close()
        margin = [m for m, _ in seen]
        at_pass = [i for i, m in enumerate(margin) if m >= 0]
        least = min((seen[i][1] for i in at_pass), default=float("nan"))
        print(f"| {path.stem} | {res.success} | {res.steps} / {res.max_steps} | "
              f"{observe.pass_angle:.4f} | {max(margin):+.4f} | "
              f"{at_pass[0] if at_pass else '-'} | {max(0.0, -margin[-1]):.4f} | "
              f"{seen[-1][1]:+.4f} | {least:+.4f} | "
              f"{margin[-1] - margin[(3 * len(margin)) // 4]:+.4f} | {demo_margin:+.4f} |")


if __name__ == "__main__":
    main()

"""Where does a 1e-15 change of a policy's weights become a different rollout?

    python studies/rollout_divergence/run.py RUN_DIR [--segment approach] [--space chosen]
                                            [--eps 1e-15] [--draws 3] [--start 0]
                                            [--round FILE.npz] [--every 5]

studies/rollout_sensitivity/run.py showed that approach rollouts change outcome when the
weights change by a relative 1e-15. This runs one rollout with the weights (fits.parquet, or
a stored refine round's theta with --round) and `--draws` with w * (1 + eps z), from the same
held-out start, in this process, and compares them step by step: the largest difference of
the policy's output (the executed action), of each sensor feature, and of the robot's state
(base and wrist position, m). It prints the first step at which each differs at all, and a
table every `--every` steps.

What it can tell apart: if the state's difference grows smoothly by a steady factor per step,
the closed loop (policy x physics) is unstable and amplifies any difference; if a feature jumps
by a large amount while the state's difference is still tiny, the feature is quantised (a blob
centroid moving by a pixel) and the jump is what the loop then carries; if the state's
difference jumps at one step with the features still equal, contact (the physics) branched.

`--open-loop` is the control that leaves out the policy and the camera: the demonstration's
own logged commands, replayed from the same start (evaluate's replay), once as logged and
`--draws` times with every base command (speed, turn) scaled by (1 + eps z). If the base's
difference still grows from ~1e-15 to millimetres, the physics alone amplifies it.
`--drive SPEED TURN` replaces the logged base commands by one constant command (turn 0: the
wheels roll straight; turn != 0: skid steering, which turns only by sliding the wheels
sideways), to see which motion amplifies.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder
# One thread per library, set before numpy, polars or the simulator load.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "POLARS_MAX_THREADS",
             "RAYON_NUM_THREADS"):
    os.environ[_var] = "1"


def _feature_diff(fa: dict, fb: dict) -> tuple[float, str]:
    """The largest |a - b| over the columns both steps have (None as NaN: a None on one side
    only counts as infinite), and its column."""
    worst, col = 0.0, ""
    for c, a in fa.items():
        b = fb.get(c)
        if a is None and b is None:
            continue
        d = float("inf") if (a is None) != (b is None) else abs(float(a) - float(b))
        if d > worst:
            worst, col = d, c
    return worst, col


def _replay_base(log, track, segment: str, scale, drive=None):
    """The base position at every step of the segment's logged commands replayed open loop
    from its restored start, each base command's (speed, turn) multiplied by scale(step);
    drive=(speed, turn): that constant base command instead of the logged one."""
    import numpy as np

    from sas_pipe.closedloop.startstate import restore_segment_start
    from sas_pipe.robot.spangle.constants import TOPIC_ARM_COMMAND, TOPIC_CMD_VEL

    span = log.spans[segment]
    ep = restore_segment_start(log, segment)
    out = []
    try:
        for step in range(span.first_step, span.last_step + 1):
            out.append(ep.robot.base_pose()[0])
            vel, arm = track.commands[TOPIC_CMD_VEL][step], track.commands[TOPIC_ARM_COMMAND][step]
            sv, sw = scale(step)
            v, w = (vel.linear.x, vel.angular.z) if drive is None else drive
            ep.robot.command_base(v * sv, w * sw)
            ep.robot.command_arm(np.asarray(arm.velocity[:4]), float(arm.velocity[4]))
            ep.physics(ep.cfg.substeps)
        out.append(ep.robot.base_pose()[0])
    finally:
        ep.close()
    return np.array(out)


def _open_loop(log, track, args, rng) -> None:
    import numpy as np

    ref = _replay_base(log, track, args.segment, lambda step: (1.0, 1.0), args.drive)
    again = _replay_base(log, track, args.segment, lambda step: (1.0, 1.0), args.drive)
    what = "logged commands" if args.drive is None else f"base command {tuple(args.drive)}"
    print(f"open loop: {args.segment}'s {what} from {log.demo_id}, "
          f"{len(ref) - 1} steps; replayed twice unchanged: max |d base| "
          f"{np.abs(ref - again).max():.3g} m")
    for d in range(args.draws):
        z = 1.0 + args.eps * rng.standard_normal((len(ref), 2))
        first = log.spans[args.segment].first_step
        other = _replay_base(log, track, args.segment,
                             lambda step, z=z, first=first: tuple(z[step - first]), args.drive)
        dist = np.linalg.norm(ref - other, axis=1)
        print(f"\n## draw {d}: base commands x (1 + {args.eps:g} z)\n| step | d base (m) |\n"
              "| --- | --- |")
        for i, v in enumerate(dist):
            if i % args.every == 0 or i == len(dist) - 1:
                print(f"| {i} | {v:.3g} |")


def main() -> None:
    import numpy as np

    from sas_pipe.artifacts.selection import compared, load_fits, load_selection
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.rollout import rollout
    from sas_pipe.closedloop.startstate import read_demo_log
    from sas_pipe.refine import RefineConfig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--segment", default="approach")
    ap.add_argument("--space", default="chosen")
    ap.add_argument("--eps", type=float, default=1e-15)
    ap.add_argument("--draws", type=int, default=3)
    ap.add_argument("--start", type=int, default=0, help="index of the held-out log, by name")
    ap.add_argument("--round", type=Path, help="a stored refine round: run its theta")
    ap.add_argument("--every", type=int, default=5)
    ap.add_argument("--open-loop", action="store_true",
                    help="replay the logged commands instead of running the policy")
    ap.add_argument("--drive", type=float, nargs=2, metavar=("SPEED", "TURN"),
                    help="with --open-loop: this constant base command (m/s, rad/s) instead "
                         "of the logged one (the arm's commands stay the logged ones)")
    args = ap.parse_args()
    _, name, _ = compared(load_selection(args.run_dir), args.segment, (args.space,))[0]
    fit = load_fits(args.run_dir)[(args.segment, name)]
    if args.round is not None:
        fit = dataclasses.replace(fit, w_policy=np.load(args.round)["theta"])
    logs = sorted((args.run_dir / "evaluate" / "logs").glob("*.mcap"))
    if args.start >= len(logs):
        raise SystemExit(f"error: no held-out log {args.start} in {args.run_dir}/evaluate/logs")
    log = read_demo_log(logs[args.start])
    n = max(s.last_step for s in log.spans.values()) + 1
    track = read_track(log.path, log.record_config().control_rate_hz, n)
    hf = RefineConfig().horizon_factor

    def run(w):
        return rollout(log, track, args.segment, dataclasses.replace(fit, w_policy=w),
                       horizon_factor=hf)

    rng = np.random.default_rng(0)
    if args.open_loop:
        _open_loop(log, track, args, rng)
        return
    base = run(fit.w_policy)
    print(f"{args.segment}/{name} ({args.space}) from {logs[args.start].stem}, weights "
          f"{args.round if args.round else 'fitted'}: unperturbed success={base.success} "
          f"steps={base.steps} residual={base.residual:.3g}")
    for d in range(args.draws):
        w = fit.w_policy * (1.0 + args.eps * rng.standard_normal(fit.w_policy.shape))
        other = run(w)
        print(f"\n## draw {d}: eps {args.eps:g}, max |dw| {np.abs(w - fit.w_policy).max():.3g}; "
              f"success={other.success} steps={other.steps} residual={other.residual:.3g}")
        k = min(len(base.actions), len(other.actions))
        rows = []
        first: dict[str, int] = {}
        for i in range(k):
            da = float(np.abs(base.actions[i] - other.actions[i]).max())
            df, col = _feature_diff(base.features[i], other.features[i])
            dbase = float(np.linalg.norm(base.base_xyz[i] - other.base_xyz[i]))
            dwrist = float(np.linalg.norm(base.wrist_xyz[i] - other.wrist_xyz[i]))
            for key, v in (("action", da), ("feature", df), ("base", dbase),
                           ("wrist", dwrist)):
                if v > 0 and key not in first:
                    first[key] = i
            rows.append((i, da, df, col, dbase, dwrist))
        print("first step that differs: " + ", ".join(
            f"{key} {first.get(key, '-')}" for key in ("action", "feature", "base", "wrist")))
        print("| step | max abs d action | max abs d feature | its column | d base (m) "
              "| d wrist (m) |\n| --- | --- | --- | --- | --- | --- |")
        for i, da, df, col, dbase, dwrist in rows:
            if i % args.every == 0 or i == k - 1:
                print(f"| {i} | {da:.3g} | {df:.3g} | {col} | {dbase:.3g} | {dwrist:.3g} |")


if __name__ == "__main__":
    main()

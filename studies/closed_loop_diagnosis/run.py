"""Why a segment's fitted policies fail closed loop: what each rollout reaches, where its
commands go, and whether it leaves the demonstrated states; and what the next skill needs.

    python studies/closed_loop_diagnosis/run.py RUN_DIR [--segment approach] [--segment grasp]
        [--spaces chosen,runner_up,worst] [--demos 3] [--tolerance-demos 2] [--no-tolerance]

RUN_DIR: a run with a selection and held-out logs in RUN/evaluate/logs (a copy of one that
`sas-pipe evaluate` has run on). Every rollout is evaluate's own (`rollout.rollout`, horizon
1.5x the demonstrated length) from the held-out logs' saved starts; an observer reads the
true state at every step. Prints, per segment:

1. **Where the fit's weight sits** (training feature tables): the share of the
   rho-weight sum_j rho^(T-1-j) of each demonstration's segment carried by its first 75 % of
   samples (uniform weighting: 0.75), median over demonstrations; the fitted policy's RMS
   action error on the training rows (in the fit's action columns, / the column's declared
   range) over the first 75 % and the last 25 % of each segment, and on its first sample, where
   the demonstrator's command jumps from the level held before the segment.
2. **Per rollout**: success; the end state against the goal (approach: x error, heading error
   and y error, and the closest the rollout came to the x and heading tolerances together;
   grasp: opening, beam, pads, grasp point to the hub's grasp point, and the closest that
   distance came); saturation (share of steps with a level at a command limit; the
   demonstration's share beside it); a stall (the base's or wrist's travel over the last
   quarter of the steps, with the levels' spread there); the levels' drift from the
   demonstration's at the same step (median |m - m_demo| / range, per quarter of the
   demonstrated length); and how far its states lie from the demonstrated ones: the median
   and p90 over its steps of the distance to the nearest training state of the segment (the
   fit's state columns scaled by their declared ranges to [0, 1]; a null sensor value is put at
   -0.5), beside the same figure for each training demonstration against the other ones
   (leave one demonstration out), the spread that is normal between demonstrations.
3. **What the next skill needs**: for approach, where the demonstrator ended the approach
   (every log's saved grasp start against the approach goal), and the grasp replay (the
   demonstration's own logged grasp commands, open loop, judged by evaluate's grasp goal test)
   from the saved grasp start with the base placed at given approach errors (ex = x_goal - x,
   ey = y_goal - y, heading off the door normal, one at a time); from each approach
   rollout's end state, the grasp replay run in place (the simulation as the rollout left it,
   velocities included; then put back), and from its end pose at rest (the base placed there in
   the saved grasp start); for grasp, the turn replay (the logged turn commands, open loop,
   judged by the turn goal test) run in place from each grasp rollout's end state.
   For grasp also the spread of the hub's grasp point in the base frame across the logs.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import numpy as np
import polars as pl
from scipy.spatial import cKDTree

from sas_pipe.artifacts.features import read_spec
from sas_pipe.artifacts.selection import load_fits, load_selection, load_summary
from sas_pipe.closedloop.rollout import apply_logged_command, rollout
from sas_pipe.closedloop.startstate import restore_segment_start
from sas_pipe.robot.spangle import task
from sas_pipe.robot.spangle.actuate import column_ranges
from sas_pipe.robot.spangle.demonstrator import GRASP_DEPTH_M
from sas_pipe.robot.spangle.goals import GoalTest
from sas_pipe.robot.spangle.robot import wrap_angle
from sas_pipe.robot.spangle.sensors import ContactSensors

NULL_AT = -0.5      # where a null sensor value sits in the scaled state (outside [0, 1])


# --- 1. the fit's weights and its in-sample action error -----------------------------------

def load_start_log(path: str | Path):
    """A log's saved start states and its demonstrated track, as evaluate reads them."""
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.startstate import read_demo_log

    log = read_demo_log(path)
    n = max(s.last_step for s in log.spans.values()) + 1
    return log, read_track(log.path, log.record_config().control_rate_hz, n)

def training_segments(run: Path, segment: str) -> list[pl.DataFrame]:
    files = load_summary(run)["files"]
    feats = run / "features"
    out = []
    for name in files:
        df = pl.read_parquet(feats / name).filter(pl.col("segment") == segment).sort("step")
        if df.height:
            out.append(df)
    return out


def weight_share(demos: list[pl.DataFrame], rho: float, frac: float = 0.75) -> float:
    shares = []
    for df in demos:
        T = df.height
        w = rho ** np.arange(T - 1, -1, -1, dtype=float)
        shares.append(w[: int(frac * T)].sum() / w.sum())
    return float(np.median(shares))


def state_matrix(df_or_rows, columns, ranges) -> np.ndarray:
    """Scaled state (rows, n_vars): (x - lo) / (hi - lo), null at NULL_AT."""
    if isinstance(df_or_rows, pl.DataFrame):
        X = np.column_stack([df_or_rows[c].cast(pl.Float64).fill_null(np.nan).to_numpy()
                             for c in columns])
    else:
        X = np.array([[np.nan if r[c] is None else r[c] for c in columns] for r in df_or_rows],
                     dtype=float).reshape(-1, len(columns))
    lo = np.array([r[0] for r in ranges])
    hi = np.array([r[1] for r in ranges])
    S = (X - lo) / (hi - lo)
    return np.where(np.isnan(S), NULL_AT, S)


def fit_errors(fit, demos: list[pl.DataFrame]) -> dict[str, float]:
    """RMS in-sample action error / declared range: first 75 %, last 25 %, first sample."""
    lo, hi = column_ranges(fit.motor, fit.motor_columns)
    parts: dict[str, list[np.ndarray]] = {"first 75%": [], "last 25%": [], "first sample": []}
    first_demo_a = []
    for df in demos:
        X = np.column_stack([df[c].cast(pl.Float64).fill_null(np.nan).to_numpy()
                             for c in fit.pi_basis.columns])
        pred = fit.pi_basis.dense(X) @ fit.w_policy     # in the policy's own basis, if any
        a = df.select(fit.motor_columns).to_numpy().astype(float)
        err = (pred - a) / (hi - lo)
        k = int(0.75 * len(err))
        parts["first 75%"].append(err[:k])
        parts["last 25%"].append(err[k:])
        parts["first sample"].append(err[:1])
        first_demo_a.append(np.abs(a[0]) / (hi - lo))
    out = {name: float(np.sqrt(np.mean(np.concatenate(v) ** 2))) for name, v in parts.items()}
    out["|action| demonstrated, first sample"] = float(np.mean(first_demo_a))
    return out


def loo_distances(demos: list[pl.DataFrame], columns, ranges) -> tuple[float, float]:
    """Median and p90 of each demonstration's states' distance to the nearest state of the
    other demonstrations (pooled over demonstrations)."""
    mats = [state_matrix(df, columns, ranges) for df in demos]
    d = []
    for i, S in enumerate(mats):
        others = np.vstack([m for j, m in enumerate(mats) if j != i])
        d.append(cKDTree(others).query(S)[0])
    d = np.concatenate(d)
    return float(np.median(d)), float(np.percentile(d, 90))


# --- 2. one rollout, observed ---------------------------------------------------------------
def replay_here(ep, log, track, segment: str) -> bool:
    """From the state `ep` is in (its velocities included): the demonstration's logged commands
    of `segment`, open loop for the logged length, judged by evaluate's goal test of that
    segment; then the state is put back (the simulation, the latch and its motors), so the
    rollout's own measurement is unchanged."""

    span = log.spans[segment]
    world = ep.world
    saved, latched = ep.p.saveState(), world.latched
    goal = GoalTest(segment)
    ok = False
    try:
        for step in range(span.first_step, span.last_step + 1):
            if goal.reached(ep):
                ok = True
                break
            apply_logged_command(ep, track, step)
        ok = ok or goal.reached(ep)
    finally:
        ep.p.restoreState(stateId=saved)
        ep.p.removeState(saved)
        world.latched = latched
        world._apply_latch_motors()
    return ok


NEXT = {"approach": "grasp", "grasp": "turn"}


class Observer:
    """Reads the true state at every step of a rollout (`rollout(..., observer=)`); at the
    rollout's end state (the goal reached, or the horizon) runs the next segment's replay from
    it (`next_from_end`: approach -> grasp replay, grasp -> turn replay)."""

    def __init__(self, segment: str, max_steps: int = 0, log=None, track=None):
        self.segment = segment
        self.rows: list[dict] = []
        self.max_steps, self.log, self.track = max_steps, log, track
        self.next_from_end: bool | None = None

    def __call__(self, i: int, ep) -> None:
        robot, world = ep.robot, ep.world
        pos, yaw = robot.base_pose()
        row = {"i": i, "x": float(pos[0]), "y": float(pos[1]), "yaw": float(yaw)}
        if self.segment == "approach":
            x_goal, y_goal = ep.demo.approach_goal()
            lin, _ = ep.p.getBaseVelocity(robot.body)
            row.update(ex=x_goal - float(pos[0]), ey=y_goal - float(pos[1]),
                       eh=wrap_angle(-yaw), speed=float(np.hypot(lin[0], lin[1])))
        elif self.segment == "grasp":
            r = ContactSensors(ep.p, robot).read()
            hub = world.handle_grasp_point(GRASP_DEPTH_M)
            row.update(opening=robot.gripper_opening(), beam=bool(r.gripper_beam),
                       pads=sum(task.pads_touching(r)),
                       hub_dist=float(np.linalg.norm(task.grasp_point(robot) - hub)))
        pending = (self.segment in NEXT and self.log is not None
                   and self.next_from_end is None)
        if pending and (i >= self.max_steps or GoalTest(self.segment).reached(ep)):
            self.next_from_end = replay_here(ep, self.log, self.track, NEXT[self.segment])
        self.rows.append(row)


def quarters(values: np.ndarray, n_demo: int) -> list[float]:
    """Median of values (steps, k) per quarter of the demonstrated length."""
    out = []
    for q in range(4):
        rows = values[q * n_demo // 4:(q + 1) * n_demo // 4]
        out.append(float(np.median(rows)) if rows.size else math.nan)
    return out


def saturated(levels: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    if not len(levels):
        return math.nan
    at = (np.abs(levels - lo) < 1e-9) | (np.abs(levels - hi) < 1e-9)
    return float(at.any(axis=1).mean())


def diagnose_rollout(run, log_path, segment, fit, tree, columns, ranges) -> dict:
    log, track = load_start_log(str(log_path))
    span = log.spans[segment]
    obs = Observer(segment, math.ceil(1.5 * span.n_steps), log, track)
    res = rollout(log, track, segment, fit, horizon_factor=1.5, observer=obs)
    levels_cols = [c.replace("a.", "m.", 1) for c in fit.motor_columns]
    lo, hi = column_ranges(fit.motor, levels_cols)
    m = np.array([[f[c] for c in levels_cols] for f in res.features]).reshape(-1, len(lo))
    _, m_demo = track.actions(fit.motor, span.first_step, span.last_step, levels_cols)
    n = min(len(m), len(m_demo))
    drift = quarters(np.abs(m[:n] - m_demo[:n]) / (hi - lo), span.n_steps)
    S = state_matrix(res.features, columns, ranges)
    dist = tree.query(S)[0] if len(S) else np.array([math.nan])
    tail = max(1, len(res.features) // 4)
    pts = res.base_xyz if segment == "approach" else res.wrist_xyz
    travel = float(np.linalg.norm(np.diff(pts[-tail - 1:], axis=0), axis=1).sum())
    spread = float(np.max(np.ptp(m[-tail:], axis=0) / (hi - lo))) if len(m) else math.nan
    st = pl.DataFrame(obs.rows)
    out = {"demo": log.demo_id, "success": res.success, "steps": res.steps,
           "demo_steps": span.n_steps, "sat": saturated(m, lo, hi),
           "sat_demo": saturated(m_demo, lo, hi), "drift": drift,
           "dist_med": float(np.median(dist)), "dist_p90": float(np.percentile(dist, 90)),
           "tail_travel_m": travel, "tail_level_spread": spread, "end": st.row(-1, named=True)}
    if segment == "approach":
        inside_x = st["ex"].abs() < task.APPROACH_TOL_M
        inside_h = st["eh"].abs() < task.APPROACH_HEADING_TOL_RAD
        both = st.filter(inside_x & inside_h)
        out["min_abs_ex"] = float(st["ex"].abs().min())
        out["steps_in_x_tol"] = int(inside_x.sum())
        out["steps_in_both"] = both.height
        out["next_from_end"] = obs.next_from_end
    elif segment == "grasp":
        out["min_hub_dist"] = float(st["hub_dist"].min())
        out["steps_beam"] = int(st["beam"].sum())
        out["next_from_end"] = obs.next_from_end
    return out


# --- 3. what the grasp needs of the approach --------------------------------------------------
def grasp_replay_from(log_path, goal_errors=None, base_pose=None) -> tuple[bool, float]:
    """The grasp replay (logged commands, open loop) from the saved grasp start with the base
    put where the approach's errors are `goal_errors` (ex, ey, heading: x_goal - x, y_goal - y,
    -yaw, as the observer measures them) or at `base_pose` (x, y, yaw)."""
    log, track = load_start_log(str(log_path))

    span = log.spans["grasp"]
    ep = restore_segment_start(log, "grasp")
    try:
        p, body = ep.p, ep.robot.body
        pos, _ = p.getBasePositionAndOrientation(body)
        if base_pose is not None:
            x, y, new_yaw = base_pose
        else:
            x_goal, y_goal = ep.demo.approach_goal()
            ex, ey, eh = goal_errors
            x, y, new_yaw = x_goal - ex, y_goal - ey, -eh
        p.resetBasePositionAndOrientation(body, [x, y, pos[2]],
                                          p.getQuaternionFromEuler([0.0, 0.0, new_yaw]))
        goal = GoalTest("grasp")
        for step in range(span.first_step, span.last_step + 1):
            if goal.reached(ep):
                return True, 0.0
            apply_logged_command(ep, track, step)
        return goal.reached(ep), goal.residual(ep)
    finally:
        ep.close()


def demonstrated_approach_ends(logs: list[Path]) -> None:
    """Where the demonstrator ended the approach: the base at each log's saved grasp start
    against the approach goal (x, y) and the door normal."""
    rows = []
    for lp in logs:
        log, _ = load_start_log(str(lp))
        ep = restore_segment_start(log, "grasp")
        try:
            pos, yaw = ep.robot.base_pose()
            x_goal, y_goal = ep.demo.approach_goal()
            rows.append((x_goal - pos[0], y_goal - pos[1], wrap_angle(-yaw)))
        finally:
            ep.close()
    e = np.abs(np.array(rows))
    print(f"\n  the demonstrations' approach ends ({len(logs)} logs): max |ex| {e[:, 0].max():.4f} m, "
          f"max |ey| {e[:, 1].max():.4f} m, max |heading| {e[:, 2].max():.4f} rad "
          f"(goal test: |ex| < {task.APPROACH_TOL_M}, |heading| < "
          f"{task.APPROACH_HEADING_TOL_RAD}, y not tested)")


def hub_spread(logs: list[Path]) -> None:
    """How far the hub's grasp point moves between starts, seen from the base (what a space
    that observes only the arm cannot know): its position in the base frame at each saved grasp
    start, the spread across the logs."""
    pts = []
    for lp in logs:
        log, _ = load_start_log(str(lp))
        ep = restore_segment_start(log, "grasp")
        try:
            pos, rot = ep.robot.link_matrix("base_link")
            pts.append(rot.T @ (ep.world.handle_grasp_point(GRASP_DEPTH_M) - pos))
        finally:
            ep.close()
    P = np.array(pts)
    d = np.linalg.norm(P - P.mean(axis=0), axis=1)
    print(f"\n  the hub's grasp point in the base frame at the grasp start ({len(logs)} logs): "
          f"std x/y/z {' / '.join(f'{v:.3f}' for v in P.std(axis=0))} m, distance from the mean "
          f"median {np.median(d):.3f} m, max {d.max():.3f} m")


def tolerance_grid(logs: list[Path]) -> None:
    """Grasp replay successes with the base placed at approach errors along one axis at a
    time (the others 0: exactly on the goal)."""
    dxs = (-0.03, -0.02, -0.015, -0.01, -0.004, 0.0, 0.004, 0.01, 0.015, 0.02, 0.03)
    dhs = (-0.03, -0.02, -0.015, -0.01, -0.005, 0.0, 0.005, 0.01, 0.015, 0.02, 0.03)

    def line(k: int, values) -> str:
        cells = []
        for v in values:
            e = [0.0, 0.0, 0.0]
            e[k] = v
            cells.append(f"{v:+.3f}: {sum(grasp_replay_from(lp, tuple(e))[0] for lp in logs)}")
        return "  ".join(cells)

    print(f"\n  grasp replay (the demonstration's logged grasp commands) from the saved grasp "
          f"start, the base placed at approach errors (successes of {len(logs)} starts):")
    print("    ex = x_goal - x (m), ey = heading = 0: " + line(0, dxs))
    print("    ey = y_goal - y (m), ex = heading = 0: " + line(1, dxs))
    print("    heading (rad), ex = ey = 0:           " + line(2, dhs))


# --- the report -------------------------------------------------------------------------------
def pick_spaces(sel: pl.DataFrame, segment: str, spec: str) -> list[tuple[str, str]]:
    s = sel.filter((pl.col("segment") == segment) & pl.col("eligible")
                   & pl.col("rank").is_not_null()).sort("rank")
    names = s["abstraction"].to_list()
    out = []
    for item in spec.split(","):
        if item == "chosen":
            out.append(("chosen", names[0]))
        elif item == "runner_up" and len(names) > 1:
            out.append(("runner_up", names[1]))
        elif item == "worst":
            out.append(("worst", names[-1]))
        elif item == "all":
            out.extend(("other", n) for n in names)
        elif item in names:
            out.append(("named", item))
    return list(dict.fromkeys(out))


def fmt(x: float, nd: int = 4) -> str:
    return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--segment", action="append", default=None)
    ap.add_argument("--spaces", default="chosen,runner_up,worst")
    ap.add_argument("--demos", type=int, default=3, help="held-out starts per space")
    ap.add_argument("--demo-ids", default=None,
                    help="comma-separated held-out logs to start from (instead of the first "
                         "--demos)")
    ap.add_argument("--tolerance-demos", type=int, default=2)
    ap.add_argument("--no-tolerance", action="store_true")
    args = ap.parse_args()
    run = args.run_dir
    sel = load_selection(run)
    fits = load_fits(run)
    cfg = load_summary(run)["config"]
    rho = float(cfg["rho"])
    print(f"run {run}: policy weighting {cfg.get('policy_weighting', 'rho')}, rho {rho}")
    logs = sorted((run / "evaluate" / "logs").glob("*.mcap"))
    if args.demo_ids:
        want = args.demo_ids.split(",")
        logs = [lp for lp in logs if lp.stem in want]
    else:
        logs = logs[: args.demos]
    for segment in args.segment or ["approach", "grasp"]:
        demos = training_segments(run, segment)
        lengths = [d.height for d in demos]
        print(f"\n== {segment}: {len(demos)} training demonstrations, {min(lengths)}-"
              f"{max(lengths)} samples; share of the rho-weight on the first 75% of the "
              f"samples: median {weight_share(demos, rho):.2e} (uniform: 0.75)")
        for role, name in pick_spaces(sel, segment, args.spaces):
            fit = fits[(segment, name)]
            row = sel.filter((pl.col("segment") == segment)
                             & (pl.col("abstraction") == name)).row(0, named=True)
            fe = fit_errors(fit, demos)
            columns, ranges = fit.basis.columns, fit.basis.ranges
            if not ranges:   # a linear basis keeps no ranges: the table's declared ones
                declared = read_spec(run / "features" / load_summary(run)["files"][0]).range_map
                ranges = tuple(declared[c] for c in columns)
            loo = loo_distances(demos, columns, ranges)
            tree = cKDTree(np.vstack([state_matrix(d, columns, ranges) for d in demos]))
            print(f"\n-- {role} {name} (rank {row['rank']}, policy ridge "
                  f"{row['policy_ridge']:g}, e_policy {row['e_policy']:.4g}, held-out action "
                  f"error {row['heldout_policy']:.4g})")
            print("   in-sample RMS action error / range: " + ", ".join(
                f"{k} {fmt(v)}" for k, v in fe.items()))
            print(f"   demonstrations' state distance to the other demonstrations (leave one "
                  f"out): median {loo[0]:.3f}, p90 {loo[1]:.3f}")
            for lp in logs:
                r = diagnose_rollout(run, lp, segment, fit, tree, columns, ranges)
                e = r["end"]
                if segment == "approach":
                    goal = (f"end ex {e['ex']:+.4f} m, heading {e['eh']:+.4f} rad, ey "
                            f"{e['ey']:+.4f} m, base speed {e['speed']:.3f} m/s; min |ex| "
                            f"{r['min_abs_ex']:.4f} m; steps in x tol {r['steps_in_x_tol']}, "
                            f"in both {r['steps_in_both']}; grasp replay from the end state "
                            f"(its velocity kept): success {r['next_from_end']}")
                elif segment == "grasp":
                    goal = (f"end opening {e['opening']:.4f} m, beam {e['beam']}, pads "
                            f"{e['pads']}, grasp point-hub {e['hub_dist']:.3f} m (min "
                            f"{r['min_hub_dist']:.3f}); beam broken {r['steps_beam']} steps; "
                            f"turn replay from the end state: success {r['next_from_end']}")
                else:
                    goal = ""
                print(f"   {r['demo']}: success {r['success']}, {r['steps']}/{r['demo_steps']} "
                      f"steps; {goal}")
                print(f"      saturated {r['sat']:.2f} of steps (demo {r['sat_demo']:.2f}); "
                      f"last quarter: travel {r['tail_travel_m']:.3f} m, level spread "
                      f"{r['tail_level_spread']:.3f}; level drift by quarter "
                      + " ".join(fmt(q, 3) for q in r["drift"])
                      + f"; state distance to the demonstrations median {r['dist_med']:.3f}, "
                        f"p90 {r['dist_p90']:.3f}")
                if segment == "approach" and not args.no_tolerance:
                    ok, res = grasp_replay_from(lp, base_pose=(e["x"], e["y"], e["yaw"]))
                    print(f"      grasp replay from this end pose at rest: success {ok}, "
                          f"residual {res:.3f}")
        if segment == "approach" and not args.no_tolerance:
            every = sorted((run / "logs").glob("*.mcap")) + sorted(
                (run / "evaluate" / "logs").glob("*.mcap"))
            demonstrated_approach_ends(every)
            tolerance_grid(logs[: args.tolerance_demos])
        if segment == "grasp":
            hub_spread(sorted((run / "logs").glob("*.mcap")) + sorted(
                (run / "evaluate" / "logs").glob("*.mcap")))


if __name__ == "__main__":
    main()

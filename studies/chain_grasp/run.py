"""Why the grasp fails after the learned approach: where the learned approach leaves the base,
against where the demonstrator leaves it, and whether that pose is what the grasp's policy
cannot start from.

    python studies/chain_grasp/run.py RUN_DIR LOG ... [--workers 2] [--out FILE.parquet]

RUN_DIR: a run selected on the recorded segments; LOG: held-out start logs (sas-pipe
recordings with saved states, e.g. RUN/evaluate/logs/demo-002000.mcap). Per start, with the
selection's chosen spaces of the approach and the grasp and evaluate's own rollout
(`closedloop.rollout.rollout`, horizon 1.5x):

1. **D**, the demonstrator's approach end: the log's saved grasp start.
2. **L**, the learned approach's end: the approach policy's rollout from the saved approach
   start, its state where the goal test first held (or at the horizon). From L in place, the
   demonstrator's own grasp controller (the handoff; state feedback, no noise).
   Measured at D and L: the approach errors ex = x_goal - x, ey = y - y_line, heading (yaw),
   the base's speed (m/s) and turn rate, the arm's joints, the gripper opening.
3. The grasp policy's rollout from D (**G_D**, evaluate's grasp rollout), from D with the base
   put at its own pose at rest (**G_DD**: velocities zeroed, the control for the placing), and
   from D with the base put at L's pose at rest (**G_DL**: the pose alone, everything else the
   demonstrator's). If the pose is why the grasp fails after the learned approach, G_DL fails
   where G_D succeeds; if G_DL succeeds as often as G_D, the pose is not it. In the robot's own
   features: the wrist marker's blob position (s.blob.wrist.x, .y) at the grasp's second step
   (the camera runs at half the control rate), from D and from D at L's pose.

Writes one row per start (--out) and prints the table and the counts.

With `--sweep`, instead: per start, the grasp policy's rollout from D with the base moved one
way at a time, at rest: the heading by each of --headings (rad, added to D's yaw), the base
sideways by each of --laterals (m, along y), and along x by each of --alongs (m, + towards the
door); one row per (start, offset), with the grasp's success and its goal residual.
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import numpy as np
import polars as pl

from sas_pipe.artifacts.selection import compared, load_fits, load_selection
from sas_pipe.closedloop.demotrack import read_track
from sas_pipe.closedloop.handoff import EndState
from sas_pipe.closedloop.rollout import rollout
from sas_pipe.closedloop.startstate import read_demo_log, restore_segment_start
from sas_pipe.robot.spangle.robot import wrap_angle


def load_start_log(log_path: str):
    """The log's start states and demonstrated track, as evaluate reads them."""
    log = read_demo_log(log_path)
    n = max(s.last_step for s in log.spans.values()) + 1
    return log, read_track(log.path, log.record_config().control_rate_hz, n, log.robot)


def chosen_fit(run: Path, segment: str):
    picked = compared(load_selection(run), segment, ("chosen",))
    return load_fits(run)[(segment, picked[0][1])]


def measure(ep) -> dict:
    robot = ep.robot
    pos, yaw = robot.base_pose()
    x_goal, y_line = ep.demo.approach_goal()
    lin, ang = ep.p.getBaseVelocity(robot.body)
    arm = robot.arm_positions()
    return {"ex_m": float(x_goal - pos[0]), "ey_m": float(pos[1] - y_line),
            "heading_rad": float(wrap_angle(yaw)), "x": float(pos[0]), "y": float(pos[1]),
            "yaw": float(yaw), "speed_m_s": float(np.hypot(lin[0], lin[1])),
            "turn_rad_s": float(ang[2]), "arm": [float(v) for v in arm],
            "opening_m": float(robot.gripper_opening())}


class PlaceBase:
    """A rollout observer that, at the start (i = 0, before anything is read), puts the base
    at `pose` (x, y, yaw; None: where it is) at rest."""

    def __init__(self, pose):
        self.pose = pose

    def __call__(self, i: int, ep) -> None:
        if i != 0:
            return
        p, body = ep.p, ep.robot.body
        pos, orn = p.getBasePositionAndOrientation(body)
        if self.pose is not None:
            x, y, yaw = self.pose
            orn = p.getQuaternionFromEuler([0.0, 0.0, yaw])
            pos = [x, y, pos[2]]
        p.resetBasePositionAndOrientation(body, pos, orn)
        p.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])


class AtEnd(EndState):
    """EndState that also measures the state it keeps (`end`; None before)."""

    end: dict | None = None

    def __call__(self, i: int, ep) -> None:
        had = self.state is not None
        super().__call__(i, ep)
        if not had and self.state is not None:
            self.end = {**measure(ep), "reached": bool(self.goal.reached(ep)), "steps": i}


def one(args) -> dict:
    run, log_path = Path(args[0]), args[1]
    log, track = load_start_log(log_path)
    robot = log.robot
    topics = None   # the log's robot's topics, which the default featurize reads
    fa, fg = chosen_fit(run, "approach"), chosen_fit(run, "grasp")
    ep = restore_segment_start(log, "grasp")
    try:
        d = measure(ep)
    finally:
        ep.close()
    span = log.spans["approach"]
    end = AtEnd("approach", span.first_step, math.ceil(1.5 * span.n_steps), robot)
    ra = rollout(log, track, "approach", fa, topics=topics, observer=end)
    lo = end.end or {}
    if end.state is not None and lo:
        ep = robot.restore_state(log.seed, log.record_config(), *end.state)
        try:
            lo["handoff"] = bool(robot.controller_reaches(ep, "grasp",
                                                          int(end.state[1]["step"]))[0])
        finally:
            ep.close()
    g_d = rollout(log, track, "grasp", fg, topics=topics)
    g_dd = rollout(log, track, "grasp", fg, topics=topics, observer=PlaceBase(None))
    g_dl = (rollout(log, track, "grasp", fg, topics=topics,
                    observer=PlaceBase((lo["x"], lo["y"], lo["yaw"]))) if lo else None)
    def blob(r, c):   # the first two steps: the camera runs at half the control rate, so
        # the first step may still read the log's last frame
        vals = [] if r is None else [f.get(c) for f in r.features[:2] if f.get(c) is not None]
        return vals[-1] if vals else None

    row = {"demo_id": log.demo_id, "approach_success": ra.success,
           "wrist_x_D": blob(g_d, "s.blob.wrist.x"), "wrist_x_DL": blob(g_dl, "s.blob.wrist.x"),
           "wrist_y_D": blob(g_d, "s.blob.wrist.y"), "wrist_y_DL": blob(g_dl, "s.blob.wrist.y"),
           "G_D": g_d.success, "G_DD": g_dd.success,
           "G_DL": None if g_dl is None else g_dl.success,
           "handoff_L": lo.get("handoff")}
    for k in ("ex_m", "ey_m", "heading_rad", "speed_m_s", "turn_rad_s", "opening_m"):
        row[f"D_{k}"], row[f"L_{k}"] = d[k], lo.get(k)
    row["arm_diff_rad"] = (float(np.max(np.abs(np.array(d["arm"]) - np.array(lo["arm"]))))
                           if lo else None)
    return row


def sweep_one(args) -> list[dict]:
    run, log_path, offsets = Path(args[0]), args[1], args[2]
    log, track = load_start_log(log_path)
    topics = None   # the log's robot's topics, which the default featurize reads
    fg = chosen_fit(run, "grasp")
    ep = restore_segment_start(log, "grasp")
    try:
        d = measure(ep)
    finally:
        ep.close()
    rows = []
    for kind, off in offsets:
        x, y, yaw = d["x"], d["y"], d["yaw"]
        if kind == "heading":
            yaw += off
        elif kind == "lateral":
            y += off
        elif kind == "along":
            x += off
        r = rollout(log, track, "grasp", fg, topics=topics,
                    observer=PlaceBase(None if kind == "none" else (x, y, yaw)))
        rows.append({"demo_id": log.demo_id, "kind": kind, "offset": off,
                     "D_ey_m": d["ey_m"], "D_heading_rad": d["heading_rad"],
                     "success": r.success, "residual": r.residual, "steps": r.steps})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("logs", nargs="+")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--sweep", action="store_true")
    ap.add_argument("--headings", default="-0.03,-0.015,0.015,0.03")
    ap.add_argument("--laterals", default="-0.03,-0.015,0.015,0.03")
    ap.add_argument("--alongs", default="")
    a = ap.parse_args()
    if a.sweep:
        def floats(v):
            return [float(x) for x in v.split(",") if x]

        offsets = ([("none", 0.0)] + [("heading", v) for v in floats(a.headings)]
                   + [("lateral", v) for v in floats(a.laterals)]
                   + [("along", v) for v in floats(a.alongs)])
        with ProcessPoolExecutor(a.workers) as pool:
            rows = [r for rs in pool.map(sweep_one, [(str(a.run), str(p), offsets)
                                                     for p in a.logs]) for r in rs]
        df = pl.DataFrame(rows)
        if a.out:
            df.write_parquet(a.out)
        with pl.Config(tbl_rows=200, tbl_width_chars=200):
            print(df)
            print(df.group_by("kind", "offset").agg(pl.col("success").sum(), pl.len())
                  .sort("kind", "offset"))
        return
    with ProcessPoolExecutor(a.workers) as pool:
        rows = list(pool.map(one, [(str(a.run), str(p)) for p in a.logs]))
    df = pl.DataFrame(rows)
    if a.out:
        df.write_parquet(a.out)
    with pl.Config(tbl_rows=100, tbl_cols=30, tbl_width_chars=250):
        print(df)
    ok = df.filter(pl.col("approach_success"))
    print(f"approach reached {ok.height}/{df.height}; on those: G_D {ok['G_D'].sum()}, "
          f"G_DD {ok['G_DD'].sum()}, G_DL {ok['G_DL'].sum()}, handoff from L "
          f"{ok['handoff_L'].sum()}")


if __name__ == "__main__":
    main()

"""What are segment's detections that match neither a phase change nor a regime switch?

    python benchmarks/segment.py RUN --phases --events-out EVENTS.parquet
    python studies/segment_unmatched/run.py RUN EVENTS.parquet [RUN EVENTS.parquet ...]
        [--tolerance 5] [--without "command jump"] [--out TABLE.csv]

RUN holds features/, logs/ and segmentation/ (a segmented run); EVENTS is what the benchmark
scores against (every phase change, arm saturation, base clamp, base cap and command jump
switch, by demonstration). For every detection left over after the benchmark's one-to-one
matching against all of them (less the kinds `--without` names), the script prints where it
lies and what changes there:

- its phase, and the signed steps to the nearest phase change and to the nearest switch;
- the command levels' jump at the cut (as merge's `cut_z`: two straight lines through the 8
  steps before and the 8 after, extrapolated to the cut, over the residual sd, at least the
  motor prior's noise sd), the level that jumps most and its z;
- from the log (MCAP), within +-tolerance steps: a change of the arm PID's set-point or of the
  gripper's (/spangle/arm/command position), the PID's integrator reaching or leaving its clip
  (+-0.2 rad s, reconstructed from the logged set-points and joint positions, as
  sas_pipe.robot.spangle.demonstrator.ArmPID integrates it), the gripper servo entering or leaving
  its rate limit, a contact sensor or the beam switching, the door or the handle starting or
  stopping to move (tf); and the line follower's branches (Demonstrator._line_follow)
  reconstructed from the logged base pose (`line_follower_events`).

Each left-over detection gets a kind: A, the first segment's end at exactly the minimum
segment length; B, a level jumps there (|z| >= 5), with the first log event within the
tolerance (in the order of KIND_ORDER); C, no jump but a log event; D, neither, and the levels
one smooth curve around it (smooth_f over up to 30 steps a side within its two segments, < 3);
E, neither, a break. Every log event is set against chance: the share of the phase's steps within
the tolerance of one. Last, the command jumps themselves: how many lie within 2 steps of a
phase change, another switch or a reconstructed branch edge (is the detector finding law
changes?).
"""

from __future__ import annotations

import argparse
import json
import math
from collections import Counter, defaultdict
from itertools import pairwise
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.artifacts.features import feature_tables
from sas_pipe.artifacts.segments import load_segments
from sas_pipe.logs.reader import open_log
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle import task
from sas_pipe.robot.spangle.demonstrator import MIN_TURN_RAD_S
from sas_pipe.robot.spangle.world import WorldLayout

DT = 1.0 / 20.0
MIN_SEGMENT_STEPS = 10   # sas-pipe segment's default --min-segment-steps
WIN = 8
# each motor level's half range (the programs' declared range is +-this)
HALF = {"m.arm.q0": 1.0, "m.arm.q1": 1.0, "m.arm.q2": 1.0, "m.arm.wrist": 1.5,
        "m.arm.gripper": SC.GRIPPER_VELOCITY_LIMIT_M_S,
        "m.navigation.speed": SC.BASE_SPEED_LIMIT_M_S, "m.navigation.turn": SC.BASE_TURN_LIMIT_RAD_S}
NOISE_SD = 1e-2   # sqrt(--motor-noise-scale) in range units (range = 2 x half)


def line_jump(y: np.ndarray, c: int) -> float:
    """z of the jump at cut c: lines through y[c-8:c] and y[c:c+8] extrapolated to c - 0.5."""
    a, b = y[max(0, c - WIN):c], y[c:c + WIN]
    if len(a) < 3 or len(b) < 3:
        return 0.0
    ta, tb = np.arange(len(a)) - len(a) + 0.5, np.arange(len(b)) + 0.5
    pa, pb = np.polyfit(ta, a, 1), np.polyfit(tb, b, 1)
    ra, rb = a - np.polyval(pa, ta), b - np.polyval(pb, tb)
    sd = max(float(np.sqrt((ra @ ra + rb @ rb) / max(len(a) + len(b) - 4, 1))), NOISE_SD)
    return float((np.polyval(pb, -0.5) - np.polyval(pa, -0.5)) / sd)


def yaw_of(q) -> float:
    x, y, z, w = q.x, q.y, q.z, q.w
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def smooth_f(y: np.ndarray, c: int, w: int) -> float:
    """Is the stretch around cut c one smooth curve? Over the w steps before and after it, the
    residual sum of squares of one quadratic in time less that of two straight lines (one a
    side), over the residual variance (at least NOISE_SD^2), the largest over the levels: a
    jump or an abrupt change of slope scores high, a smooth curve (and a smooth law's
    arbitrary cut in it) near 0 (chi-square with 1 degree of freedom)."""
    a, b = max(0, c - w), min(len(y), c + w)
    if c - a < 3 or b - c < 3:
        return 0.0
    t = np.arange(a, b) - c + 0.5
    Y = y[a:b]
    Qd = np.column_stack([np.ones_like(t), t, t * t])
    Ld = np.column_stack([t < 0, (t < 0) * t, t > 0, (t > 0) * t]).astype(float)
    rq = Y - Qd @ np.linalg.lstsq(Qd, Y, rcond=None)[0]
    rl = Y - Ld @ np.linalg.lstsq(Ld, Y, rcond=None)[0]
    s2 = np.maximum(NOISE_SD ** 2, (rl * rl).sum(axis=0) / max(len(t) - 4, 1))
    return float((((rq * rq).sum(axis=0) - (rl * rl).sum(axis=0)) / s2).max())


def log_series(path: Path, n: int) -> dict[str, np.ndarray]:
    """Per control step: arm set-points (4) and gripper set-point, joint positions of the arm,
    contacts (5 + touch + beam), door and handle angles (yaw / roll of their tf frames)."""
    target = np.full((n, 5), np.nan)
    q = np.full((n, 4), np.nan)
    contact = np.zeros((n, 7), dtype=bool)
    door = np.full(n, np.nan)
    handle = np.full(n, np.nan)
    opening = np.full(n, np.nan)
    base = np.full((n, 3), np.nan)
    counters: Counter = Counter()
    arm_names = list(SC.ARM_JOINTS) + [SC.WRIST_JOINT]
    with open_log(path) as log:
        layout = WorldLayout(**json.loads(log.metadata["layout"]))
        for topic, _t, msg in log.messages([SC.TOPIC_ARM_COMMAND, SC.TOPIC_JOINT_STATES,
                                            SC.TOPIC_CONTACTS, SC.TOPIC_TF]):
            i = counters[topic]
            counters[topic] += 1
            if i >= n:
                continue
            if topic == SC.TOPIC_ARM_COMMAND:
                target[i] = np.asarray(msg.position, float)[:5]
            elif topic == SC.TOPIC_JOINT_STATES:
                names = list(msg.name)
                pos = np.asarray(msg.position, float)
                q[i] = [pos[names.index(j)] for j in arm_names]
                fingers = [pos[names.index(j)] for j in SC.FINGER_JOINTS if j in names]
                opening[i] = float(np.sum(fingers)) if fingers else np.nan
            elif topic == SC.TOPIC_CONTACTS:
                contact[i] = list(msg.in_contact) + [msg.gripper_touch, msg.gripper_beam]
            else:
                for tr in msg.transforms:
                    if tr.child_frame_id == SC.FRAME_BASE:
                        base[i] = [tr.transform.translation.x, tr.transform.translation.y,
                                   yaw_of(tr.transform.rotation)]
                    elif tr.child_frame_id == SC.FRAME_DOOR:
                        door[i] = yaw_of(tr.transform.rotation)
                    elif tr.child_frame_id == SC.FRAME_HANDLE:
                        r = tr.transform.rotation
                        handle[i] = float(np.arctan2(2 * (r.w * r.x + r.y * r.z),
                                                     1 - 2 * (r.x * r.x + r.y * r.y)))
    return {"target": target, "q": q, "contact": contact, "door": np.unwrap(door),
            "handle": np.unwrap(handle), "opening": opening,
            "base": base, "layout": layout}


def edges(on: np.ndarray, run: int = 3) -> list[int]:
    """Steps where a boolean series changes, ignoring flickers shorter than `run` steps."""
    on = on.astype(bool)
    out, last = [], on[0]
    i = 1
    while i < len(on):
        if on[i] != last and np.all(on[i:i + run] == on[i]):
            out.append(i)
            last = on[i]
        i += 1
    return out


def log_events(s: dict[str, np.ndarray]) -> dict[str, list[int]]:
    """The steps of each kind of event in the log."""
    tgt = s["target"]
    d_arm = np.abs(np.diff(tgt[:, :4], axis=0)).max(axis=1)
    d_grip = np.abs(np.diff(tgt[:, 4]))
    ev: dict[str, list[int]] = {
        "arm set-point jumps": [int(i) + 1 for i in np.flatnonzero(d_arm > 0.02)],
        "gripper set-point change": [int(i) + 1 for i in np.flatnonzero(d_grip > 1e-6)],
    }
    # the PID's integrator (ArmPID: clip(integral + err dt, +-0.2)); err from the logged
    # set-point and joint positions (encoder noise included)
    integ = np.zeros(4)
    at_clip = np.zeros((len(tgt), 4), dtype=bool)
    for i in range(len(tgt)):
        err = tgt[i, :4] - s["q"][i]
        integ = np.clip(integ + np.nan_to_num(err) * DT, -0.2, 0.2)
        at_clip[i] = np.abs(integ) >= 0.2 - 1e-9
    ev["integrator clip"] = sorted({e for j in range(4) for e in edges(at_clip[:, j])})
    op = s["opening"]
    if np.isfinite(op).all():
        rate = SC.GRIPPER_SERVO_GAIN_PER_S * (tgt[:, 4] - op)
        ev["gripper rate limit"] = edges(np.abs(rate) >= SC.GRIPPER_VELOCITY_LIMIT_M_S)
    ev["contact"] = sorted({e for j in range(7) for e in edges(s["contact"][:, j], 2)})
    for name in ("door", "handle"):
        w = np.abs(np.gradient(s[name])) / DT
        ev[f"{name} starts/stops moving"] = edges(w > 0.02)
    return ev


def line_follower_events(s: dict, phases: list[str]) -> dict[str, list[int]]:
    """The line follower's branches (Demonstrator._line_follow) reconstructed from the logged
    base pose, in the phases that run it: the heading set-point clipped at max_heading, the
    speed at its cap, the minimum turn, the turn past the robot's limit, cos(herr)^2 below 0.5.
    An edge of any is a change of the command's law."""
    lay = s["layout"]
    x, y, yaw = s["base"].T
    n = len(x)
    flags = {k: np.zeros(n, dtype=bool) for k in
             ("heading clip", "speed cap", "min turn", "turn limit", "cos2 < 0.5")}
    ph = np.array(phases)
    drive_end = np.flatnonzero(ph == "approach.drive")
    x_goal_app = x[drive_end[-1]] if len(drive_end) else np.nan
    params = {"approach.drive": (lay.hub_y_m, x_goal_app, 0.3, 3.0, 0.6),
              "traverse.drive": (task.traverse_line_y(lay),
                                 lay.wall_x_m + task.TRAVERSE_PAST_M + 0.3, 0.2, 2.0, 0.3),
              "push.push": (task.traverse_line_y(lay), lay.wall_x_m + 1.5, 0.15, 1.5, 0.2)}
    for i in range(n):
        if ph[i] not in params or not np.isfinite(x[i]):
            continue
        y_line, x_goal, v_max, k_lat, max_h = params[ph[i]]
        raw = -math.atan(k_lat * (y[i] - y_line))
        heading = min(max(raw, -max_h), max_h)
        herr = math.atan2(math.sin(heading - yaw[i]), math.cos(heading - yaw[i]))
        flags["heading clip"][i] = abs(raw) > max_h
        flags["speed cap"][i] = abs(1.2 * (x_goal - x[i])) > v_max
        flags["min turn"][i] = 0.01 < abs(herr) and abs(4 * herr) < MIN_TURN_RAD_S
        flags["turn limit"][i] = abs(4 * herr) > SC.BASE_TURN_LIMIT_RAD_S
        flags["cos2 < 0.5"][i] = math.cos(herr) ** 2 < 0.5
    return {f"lf: {k}": edges(v) for k, v in flags.items()}


def unmatched(events: list[int], found: list[int], tol: int) -> list[int]:
    """The detections benchmarks/segment.py's one-to-one matching leaves unmatched."""
    pairs = sorted((abs(f - t), i, j) for i, t in enumerate(events) for j, f in enumerate(found)
                   if abs(f - t) <= tol)
    got, used = set(), set()
    for _, i, j in pairs:
        if i not in got and j not in used:
            got.add(i)
            used.add(j)
    return [f for j, f in enumerate(found) if j not in used]


def nearest(x: int, events: list[int]) -> int | None:
    return min((e - x for e in events), key=abs, default=None)


KIND_ORDER = ["lf: heading clip", "lf: speed cap", "lf: min turn", "lf: turn limit",
              "lf: cos2 < 0.5", "arm set-point jumps", "gripper set-point change", "gripper rate limit",
              "integrator clip", "contact", "door starts/stops moving",
              "handle starts/stops moving"]


JUMPS: list[dict] = []
ALL: list[dict] = []
CHANCE: dict = defaultdict(lambda: np.zeros(2, dtype=int))   # (run, phase, kind): steps, near


SWITCH_KINDS = ("arm saturation", "base clamp", "base cap", "command jump")


def study(run: Path, events_file: Path, tol: int, without: set[str]) -> list[dict]:
    seg = load_segments(run)
    ev_all = pl.read_parquet(events_file)
    rows = []
    for p in feature_tables(run):
        df = pl.read_parquet(p).sort("step")
        demo = df["demo_id"][0]
        pidx = df["phase_index"].to_numpy()
        names = df["phase"].to_list()
        cuts = [int(c) for c in np.flatnonzero(np.diff(pidx)) + 1]
        mine_ev = ev_all.filter(pl.col("demo_id") == demo)
        of = {k: mine_ev.filter(pl.col("kind") == k)["step"].to_list()
              for k in ("phase change",) + SWITCH_KINDS}
        assert of["phase change"] == cuts, f"{demo}: the events file is of another run"
        sw = sorted({e for k in SWITCH_KINDS if k not in without for e in of[k]})
        events = sorted(set(cuts) | set(sw))
        mine = seg.filter(pl.col("demo_id") == demo).sort("start_step")
        found = mine["start_step"].to_list()[1:]
        left = unmatched(events, found, tol)
        scaled = np.column_stack([df[c].to_numpy() / (2 * h) for c, h in HALF.items()])
        starts, ends = mine["start_step"].to_list(), mine["end_step"].to_list()
        for i in range(1, len(starts)):
            c = starts[i]
            span = min(c - starts[i - 1], ends[i] - c + 1)
            ALL.append({"run": run.name, "phase": names[c], "left_over": c in left,
                        **{f"F{w}": smooth_f(scaled, c, min(w, span)) for w in (8, 30)}})
        series = log_series(run / "logs" / f"{demo}.mcap", df.height)
        logev = log_events(series) | line_follower_events(series, names)
        levels = {c: df[c].to_numpy() / (2 * h) for c, h in HALF.items()}
        for k in KIND_ORDER + ["phase change", "switch"]:
            ev = cuts if k == "phase change" else sw if k == "switch" else logev.get(k, [])
            near = np.zeros(df.height, dtype=bool)
            for e in ev:
                near[max(0, e - tol):e + tol + 1] = True
            for ph in set(names):
                sel = np.array(names) == ph
                CHANCE[(run.name, ph, k)] += np.array([sel.sum(), (near & sel).sum()])
        for f in left:
            z = {c: line_jump(y, f) for c, y in levels.items()}
            top = max(z, key=lambda c: abs(z[c]))
            near = {k: nearest(f, v) for k, v in logev.items()}
            event = next((k for k in KIND_ORDER if near.get(k) is not None
                          and abs(near[k]) <= tol), "none in the log")
            i = starts.index(f)
            f30 = smooth_f(scaled, f, min(30, f - starts[i - 1], ends[i] - f + 1))
            if i == 1 and f == MIN_SEGMENT_STEPS:
                kind = "A: the first segment, of exactly the minimum length"
            elif abs(z[top]) >= 5:
                kind = f"B: a level jumps (|z| >= 5); log: {event}"
            elif event != "none in the log":
                kind = f"C: no jump; log: {event}"
            elif f30 < 3:
                kind = "D: no jump, nothing in the log, one smooth curve (F30 < 3)"
            else:
                kind = "E: no jump, nothing in the log, a break (F30 >= 3)"
            seg_row = mine.filter(pl.col("start_step") == f)
            prev = mine.filter(pl.col("end_step") == f - 1)
            rows.append({
                "run": run.name, "demo": demo, "step": f, "phase": names[f],
                "phase_before": names[f - 1],
                "to_phase_change": nearest(f, cuts), "to_switch": nearest(f, sw),
                "top_level": top, "top_z": round(z[top], 1),
                "n_levels_z>3": sum(abs(v) > 3 for v in z.values()),
                "len_before": int(prev["end_step"][0] - prev["start_step"][0] + 1)
                if prev.height else None,
                "len_after": int(seg_row["end_step"][0] - f + 1),
                "skill_before": prev["skill"][0] if prev.height else None,
                "skill_after": seg_row["skill"][0],
                "event": event, "F30": round(f30, 1), "kind": kind,
                **{f"d:{k}": near.get(k) for k in KIND_ORDER}})
        # the command jumps: at a phase change, another switch, or a branch edge in the log?
        other = sorted(set(cuts) | {e for k in SWITCH_KINDS[:3] for e in of[k]})
        near2 = np.zeros(df.height, dtype=bool)
        for o in other:
            near2[max(0, o - 2):o + 3] = True
        CHANCE[(run.name, "*", "jump: within 2 of a phase change or switch")] += np.array(
            [df.height, near2.sum()])
        for e in of["command jump"]:
            why = "phase change or switch" if any(abs(e - o) <= 2 for o in other) else next(
                (k for k in KIND_ORDER if any(abs(e - o) <= 2 for o in logev.get(k, []))),
                "nothing")
            JUMPS.append({"run": run.name, "demo": demo, "step": e, "phase": names[e],
                          "at": why})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pairs", nargs="+", type=Path, help="RUN EVENTS.parquet, repeated")
    ap.add_argument("--tolerance", type=int, default=5)
    ap.add_argument("--without", action="append", default=[], choices=SWITCH_KINDS,
                    help="leave this kind of switch out of the matching (repeatable)")
    ap.add_argument("--out", type=Path)
    a = ap.parse_args()
    if len(a.pairs) % 2:
        ap.error("give RUN EVENTS.parquet pairs")
    rows = [r for run, ev in zip(a.pairs[::2], a.pairs[1::2])
            for r in study(run, ev, a.tolerance, set(a.without))]
    t = pl.DataFrame(rows)
    if a.out:
        t.write_csv(a.out)
    with pl.Config(tbl_rows=-1, tbl_cols=-1, tbl_width_chars=250, fmt_str_lengths=70):
        print(t.drop([c for c in t.columns if c.startswith("d:")]))
        print(t.group_by("run", "kind").len().sort("run", "kind"))
        print(t.group_by("run", "kind", "phase").len().sort("run", "kind", "len",
                                                            descending=[False, False, True]))
        print(t.group_by("run", "phase").len().sort("run", "len", descending=[False, True]))
        # each kind: the left-over detections within tol of one (any order) against the share
        # of the phase's steps within tol of one (a detection at a random step of that phase)
        out = []
        for (run, ph), g in t.group_by("run", "phase"):
            for k in KIND_ORDER + ["phase change", "switch"]:
                col = {"phase change": "to_phase_change", "switch": "to_switch"}.get(k, f"d:{k}")
                hit = sum(v is not None and abs(v) <= a.tolerance for v in g[col].to_list())
                n_steps, n_near = CHANCE[(run, ph, k)]
                if hit or n_near:
                    out.append({"run": run, "phase": ph, "kind": k, "left_over": g.height,
                                "near_one": hit, "share": round(hit / g.height, 2),
                                "chance": round(n_near / max(n_steps, 1), 2)})
        print(pl.DataFrame(out).filter(pl.col("left_over") >= 5)
              .sort("run", "phase", "share", descending=[False, False, True]))
        print(t.group_by("run", "top_level").len().sort("run", "len", descending=[False, True]))
        f = pl.DataFrame(ALL)
        print("every detection's smooth_f (windows of 8 and of up to 30 steps, within the two "
              "segments): left over against matched")
        bins = [0, 3, 6, 10, 20, 50, float("inf")]
        for w in (8, 30):
            print(pl.DataFrame([{"run": r, "window": w, "F from": lo, "to": hi,
                                 "left over": int(g.filter(pl.col("left_over")).height),
                                 "matched": int(g.filter(~pl.col("left_over")).height)}
                                for r in f["run"].unique().sort().to_list()
                                for lo, hi in pairwise(bins)
                                for g in [f.filter((pl.col("run") == r) & (pl.col(f"F{w}") >= lo)
                                                   & (pl.col(f"F{w}") < hi))]]))
        j = pl.DataFrame(JUMPS)
        print("command jumps, what lies within 2 steps of each:")
        print(j.group_by("run", "at").len().sort("run", "len", descending=[False, True]))
        for r in j["run"].unique().sort().to_list():
            n_steps, n_near = CHANCE[(r, "*", "jump: within 2 of a phase change or switch")]
            print(f"{r}: steps within 2 of a phase change or another switch (chance): "
                  f"{n_near / n_steps:.0%}")
        print(j.filter(pl.col("at") != "phase change or switch")
              .group_by("run", "phase", "at").len().sort("run", "len", descending=[False, True]))


if __name__ == "__main__":
    main()

"""The world's and the demonstrator's conditions on a recorded run (issue 10's "must show").

    python benchmarks/world_conditions.py RUN_DIR [--workers N]
    python benchmarks/world_conditions.py --handle-range     # the handle's detection range
    python benchmarks/world_conditions.py --push-tolerance   # push outcome vs the arm's pose

For every log in RUN/logs it prints, per demonstration:

- success and every segment's length (control steps), from the log's metadata;
- the demonstrator's phase transitions and the sensed event that triggered each, and the steps a
  reached goal was held back by min_segment_steps (0 = no segment needed the minimum);
- traverse: the door angle's change (max - min over the segment) and the control steps with any
  robot-door contact point;
- reposition's end: where the fingertips are relative to the base (ahead, left offset past
  `task.push_min_left`, height), the spread the reposition goal's tolerances must cover;
- the arm's commanded joint velocities in push and traverse (RMS over the segment, as a
  fraction of each joint's limit: the arm is held, so these are navigation-only skills);
- the handle blob at the start of the approach: the fraction of the approach before the first
  step with a handle blob (the featurizer's own `blob[handle]` program over the log's images,
  as `sas-pipe featurize` computes it), and the null fraction over the approach's first 20 %.

`--push-tolerance` runs seed 0 with the demonstrator's push pose moved left or right of
`task.push_min_left` (the reposition goal's band widened so every pose is accepted) and prints
whether the push still opens the door to the pass angle with the fingertips on the panel, and
whether the traverse then touches the door: the evidence for PUSH_READY_LEFT_M.

`--handle-range` renders, with the recorder's own left camera and the blob detector, the world of
seed 0 with the robot placed facing the door at camera-to-handle distances 3.6 m down to 1.1 m
and 0-0.6 m to the side, and prints the blob's area (0 = not detected) at each.

The log holds neither the demonstrator's transitions nor contacts with the door (no topic for
them), so each seed is simulated again with the log's own config, cameras off (the cameras do
not change the physics or the demonstrator, which reads the simulator's truth); the script
checks that the simulation repeats the log's segments step for step and says so.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

# The repository root, in place of this script's folder: benchmarks/select.py would shadow the
# standard library's select module.
sys.path[0] = str(Path(__file__).resolve().parents[1])

import numpy as np

from sas_pipe import constants as C
from sas_pipe.abstractions.config import FeaturizeConfig
from sas_pipe.abstractions.registry import SENSORS
from sas_pipe.abstractions.step import StepFeaturizer
from sas_pipe.logs import open_log
from sas_pipe.record import task
from sas_pipe.record.config import RecordConfig
from sas_pipe.record.episode import Episode

MIN_SEGMENT_STEPS = 40
BLOB_NULL_PREFIX = 0.20   # the handle must be undetectable over this first fraction of approach


def log_metadata(path: Path) -> dict:
    with open_log(path) as log:
        return dict(log.metadata)


class Probe:
    """Episode sink: per control step, the door angle and any robot-door contact."""

    def __init__(self):
        self.rows: list[tuple[int, int, float, int]] = []
        self.arm: list[tuple[int, ...]] = []
        self.reposition_end = None

    def segment_start(self, ep, segment, step):
        if segment == C.SEGMENTS.index("push"):   # the state reposition ended in
            f, left, z = task.in_base_frame(ep.robot, task.fingertip_point(ep.robot))
            self.reposition_end = {"forward_m": float(f), "left_past_min_m": float(
                left - task.push_min_left(ep.world.layout)), "height_m": float(
                z + task.BASE_HEIGHT_M)}

    def control_step(self, ep, data):
        contacts = ep.p.getContactPoints(bodyA=ep.robot.body, bodyB=ep.world.door)
        self.rows.append((data.step, data.command.segment, ep.world.door_angle(), len(contacts)))
        self.arm.append((data.command.segment, *data.command.arm_rad_s))


def simulate(seed: int, cfg: RecordConfig) -> dict:
    ep = Episode(seed, cfg.replace(cameras=False))
    probe = Probe()
    try:
        success = ep.run(probe)
        spans = ep.demo.segment_spans(ep.last_step)
        transitions = [t.as_dict() for t in ep.demo.transitions]
        held = ep.demo.held_steps
        pass_angle = task.pass_angle(ep.layout)
    finally:
        ep.close()
    rows = np.array(probe.rows, float)
    trav = rows[rows[:, 1] == C.SEGMENTS.index("traverse")]
    arm = np.array(probe.arm, float)
    limits = np.array([C.ARM_VELOCITY_LIMIT_RAD_S[j] for j in (*C.ARM_JOINTS, C.WRIST_JOINT)])
    arm_rms = {name: float((np.sqrt((arm[arm[:, 0] == k, 1:] ** 2).mean(axis=0)) / limits).max())
               for k, name in enumerate(C.SEGMENTS) if (arm[:, 0] == k).any()}
    return {"success": success, "spans": [list(s) for s in spans], "transitions": transitions,
            "held_steps": held, "pass_angle": pass_angle,
            "traverse_door_change": float(trav[:, 2].max() - trav[:, 2].min()) if len(trav)
            else None,
            "traverse_contact_steps": int((trav[:, 3] > 0).sum()) if len(trav) else None,
            "door_at_push_start": float(rows[rows[:, 1] == C.SEGMENTS.index("push")][0, 2])
            if (rows[:, 1] == C.SEGMENTS.index("push")).any() else None,
            "reposition_end": probe.reposition_end, "arm_rms": arm_rms}


def handle_blob_start(path: Path, approach: tuple[int, int]) -> dict:
    """The featurizer's blob[handle] per control step of the approach (features taken once all
    of a step's messages are in, as the feature table has them)."""
    fz = StepFeaturizer([SENSORS["blob"]("handle")], FeaturizeConfig().topics)
    first, last = approach
    seen: list[bool] = []
    current = None
    with open_log(path) as log:
        for topic, t_ns, msg in log.messages(list(fz.input_topics)):
            if current is not None and t_ns != current:
                seen.append(fz.features()["s.blob.handle.x"] is not None)
                if len(seen) > last:
                    break
            current = t_ns
            fz.update(topic, msg)
        else:
            seen.append(fz.features()["s.blob.handle.x"] is not None)
    seen = seen[first:last + 1]
    n = len(seen)
    first_seen = next((i for i, s in enumerate(seen) if s), n)
    head = seen[:max(1, round(BLOB_NULL_PREFIX * n))]
    return {"approach_steps": n, "null_prefix_fraction": first_seen / n,
            "null_fraction_first_20pct": 1.0 - sum(head) / len(head)}


def handle_range() -> None:
    import cv2

    from sas_pipe.abstractions.blob_detect import TARGET_HUES, colour_mask, largest_blob

    ep = Episode(0, RecordConfig())
    try:
        hub = ep.world.handle_grasp_point(0.0)
        distances = np.round(np.arange(3.6, 1.05, -0.1), 1)
        print("camera-to-handle distance (m): " + " ".join(f"{d:4.1f}" for d in distances))
        for lateral in (0.0, 0.2, 0.4, 0.6):
            areas = []
            for d in distances:
                # the left camera sits 0.075 m behind base_link along x
                ep.p.resetBasePositionAndOrientation(
                    ep.robot.body, [hub[0] - d + 0.075, hub[1] + lateral, 0.095], [0, 0, 0, 1])
                ep.world.show_floor_from(ep.camera.floor_start_x())
                hsv = cv2.cvtColor(ep.camera.render("left")[:, :, ::-1], cv2.COLOR_BGR2HSV)
                blob = largest_blob(colour_mask(hsv, TARGET_HUES["handle"]))
                areas.append(0 if blob is None else blob.area_px)
            far = next((d for d, a in zip(distances, areas) if a), None)
            print(f"{lateral:.1f} m aside, blob px:         " + " ".join(f"{a:4d}" for a in areas)
                  + f"   (first detected at {far} m)")
    finally:
        ep.close()


def push_tolerance() -> None:
    band, fwd = task.PUSH_READY_LEFT_M, task.PUSH_READY_FORWARD_M
    left0, fwd0 = task.PUSH_LEFT_MARGIN_M, task.PUSH_FORWARD_M
    print(f"reposition goal band: left past push_min_left {band[0]:+.3f} .. {band[1]:+.3f} m, "
          f"ahead {fwd[0]:.2f} .. {fwd[1]:.2f} m")
    poses = [(left, fwd0) for left in (-0.03, -0.01, 0.0, 0.005, 0.025, 0.05, 0.07, 0.09, 0.12)]
    poses += [(left0, f) for f in (0.45, 0.50, 0.56, 0.68)]
    try:
        task.PUSH_READY_LEFT_M, task.PUSH_READY_FORWARD_M = (-1.0, 1.0), (0.0, 1.0)
        for left, forward in poses:
            task.PUSH_LEFT_MARGIN_M, task.PUSH_FORWARD_M = left, forward
            r = simulate(0, RecordConfig())
            push = [t for t in r["transitions"] if t["segment"] == "push"]
            opened = any(t["event"] == "door_angle" for t in push)
            print(f"  pose {left:+.3f} m left, {forward:.2f} m ahead: demonstration success {r['success']}, door to the pass "
                  f"angle by the push {opened}, traverse door change "
                  f"{r['traverse_door_change'] if r['traverse_door_change'] is not None else 'n/a'}"
                  f", traverse contact steps {r['traverse_contact_steps']}")
    finally:
        task.PUSH_READY_LEFT_M, task.PUSH_READY_FORWARD_M = band, fwd
        task.PUSH_LEFT_MARGIN_M, task.PUSH_FORWARD_M = left0, fwd0


def one(path: Path) -> dict:
    meta = log_metadata(path)
    cfg = RecordConfig(**json.loads(meta["config"]))
    sim = simulate(int(meta["seed"]), cfg)
    spans = json.loads(meta["segments"])
    approach = next((a, b) for n, a, b in spans if n == "approach")
    out = {"demo": meta["demo_id"], "seed": int(meta["seed"]),
           "success": meta["success"] == "true", "spans": spans,
           "same_as_log": sim["spans"] == spans and sim["success"] == (meta["success"] == "true"),
           **{k: v for k, v in sim.items() if k not in ("spans", "success")}}
    out["handle_blob"] = handle_blob_start(path, approach) if cfg.cameras else None
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, nargs="?")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--handle-range", action="store_true")
    ap.add_argument("--push-tolerance", action="store_true")
    args = ap.parse_args()
    if args.handle_range:
        handle_range()
        return
    if args.push_tolerance:
        push_tolerance()
        return
    if args.run is None:
        sys.exit("error: give RUN_DIR (or --handle-range)")
    logs = sorted((args.run / C.LOGS_DIR).glob("*.mcap"))
    if not logs:
        sys.exit(f"error: no logs in {args.run / C.LOGS_DIR}")
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(one, logs))
    events: Counter = Counter()
    for r in results:
        lengths = {n: b - a + 1 for n, a, b in r["spans"]}
        print(f"{r['demo']} seed {r['seed']}: success {r['success']}, segments {lengths}, "
              f"re-simulation repeats the log: {r['same_as_log']}")
        for t in r["transitions"]:
            events[t["event"]] += 1
            print(f"    step {t['step']:4d} {t['segment']:10s} {t['before']:>8s} -> "
                  f"{t['after']:<8s} on {t['event']}: {t['detail']}")
        print(f"  steps held by min_segment_steps: {r['held_steps']}")
        if r["traverse_door_change"] is not None:
            print(f"  traverse: door angle change {r['traverse_door_change']:.4f} rad, steps with "
                  f"robot-door contact {r['traverse_contact_steps']}; pass angle "
                  f"{r['pass_angle']:.3f} rad; door at push start {r['door_at_push_start']:.4f}")
        if r["reposition_end"] is not None:
            e = r["reposition_end"]
            print(f"  reposition end: fingertips {e['forward_m']:.3f} m ahead, "
                  f"{e['left_past_min_m']:+.4f} m left of push_min_left, {e['height_m']:.3f} m "
                  "high")
        print("  arm command RMS / limit: " + ", ".join(
            f"{k} {v:.3f}" for k, v in r["arm_rms"].items()))
        b = r["handle_blob"]
        if b is not None:
            print(f"  handle blob: null over the first {100 * b['null_prefix_fraction']:.1f} % of "
                  f"the approach ({b['approach_steps']} steps); null fraction over its first "
                  f"20 %: {b['null_fraction_first_20pct']:.2f}")
    n = len(results)
    ok = sum(r["success"] for r in results)
    long_enough = sum(min(b - a + 1 for _, a, b in r["spans"]) >= MIN_SEGMENT_STEPS
                      for r in results if len(r["spans"]) == len(C.SEGMENTS))
    trav = [r for r in results if r["traverse_door_change"] is not None]
    print(f"\nsuccess: {ok} of {n}; all six segments >= {MIN_SEGMENT_STEPS} steps: "
          f"{long_enough} of {n}; shortest segment "
          f"{min(b - a + 1 for r in results for _, a, b in r['spans'])} steps; re-simulation "
          f"repeats the log in {sum(r['same_as_log'] for r in results)} of {n}")
    if trav:
        ch = [r["traverse_door_change"] for r in trav]
        print(f"traverse: door angle change max {max(ch):.4f} rad (median "
              f"{statistics.median(ch):.4f}), demonstrations with <= 0.02 rad: "
              f"{sum(c <= 0.02 for c in ch)} of {len(trav)}; with any robot-door contact: "
              f"{sum(r['traverse_contact_steps'] > 0 for r in trav)} of {len(trav)}")
    ends = [r["reposition_end"] for r in results if r["reposition_end"] is not None]
    if ends:
        for key in ("forward_m", "left_past_min_m", "height_m"):
            v = [e[key] for e in ends]
            print(f"reposition end {key}: min {min(v):+.4f} max {max(v):+.4f} "
                  f"(mean {statistics.mean(v):+.4f}, sd {statistics.pstdev(v):.4f})")
    blobs = [r["handle_blob"] for r in results if r["handle_blob"] is not None]
    if blobs:
        pre = [b["null_prefix_fraction"] for b in blobs]
        print(f"handle blob null over at least the first 20 % of the approach: "
              f"{sum(p >= BLOB_NULL_PREFIX for p in pre)} of {len(blobs)} (null prefix min "
              f"{100 * min(pre):.1f} %, median {100 * statistics.median(pre):.1f} %)")
    for seg in ("reposition", "push", "traverse"):
        v = [r["arm_rms"][seg] for r in results if seg in r["arm_rms"]]
        if v:
            print(f"arm command RMS / limit in {seg}: max {max(v):.4f} (median "
                  f"{statistics.median(v):.4f}) over {len(v)} demonstrations")
    held = sum(r["held_steps"] for r in results)
    print(f"phase transitions by triggering event: {dict(sorted(events.items()))}; steps a "
          f"reached goal waited for min_segment_steps: {held}")
    # The sonar hole's bearing against the doorway's truth, pooled over the run's logs
    # (benchmarks/sonar_hole_truth.py, which also prints it per log).
    from benchmarks.sonar_hole_truth import print_summary, sonar_hole_errors

    print_summary(f"sonar hole, {n} log(s)", sonar_hole_errors(args.run))


if __name__ == "__main__":
    main()

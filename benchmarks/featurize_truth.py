"""Featurize against the simulator's truth on recorded logs (the issue's "must show" item 2).

    python benchmarks/featurize_truth.py RUN_DIR_OR_LOG [...] [--camera left]

For every log: replays it through the same StepFeaturizer the stage uses (programs blob[door],
blob[handle], sonar_hole) and, from the log's /tf and camera_info (the recorder's true poses,
which the featurizer itself never reads), computes per control step:

- the door's true position (the origin of the TF frame `door`) projected through the camera
  (pinhole K, frame camera_*_optical, ROS pixel convention: pixel i's centre at u = i), against
  the door blob's centroid: median distance in % of the image width over the demonstration
  (target < 5 %); the same for the handle;
- visibility: the blob is null exactly when the projected point is outside the image or behind
  the camera (counts of the four cases; disagreements are reported, not hidden);
- the sonar hole's centre bearing against the true bearing, from the base, of the open part of
  the doorway once the door is open (its yaw more than 30 degrees from the shut pose): the
  midpoint between the latch-side jamb and the panel's free edge, which are what the two jamb
  echoes of the hole are (the panel still blocks the hinge side), while the base is still in
  the room; once the base has crossed the wall plane, against the bearing of the doorway's
  centre (the panel centre while shut) it came through. The door frame `door` is the panel's
  centre; the jamb and free edge follow from the recorder's door width (sas_pipe.record.world).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from pathlib import Path

import numpy as np

# The repository root, in place of this script's folder: benchmarks/select.py would shadow the
# standard library's select module.
sys.path[0] = str(Path(__file__).resolve().parents[1])

from sas_pipe import constants as C  # noqa: E402
from sas_pipe.abstractions.config import FeaturizeConfig  # noqa: E402
from sas_pipe.abstractions.registry import SENSORS  # noqa: E402
from sas_pipe.abstractions.step import StepFeaturizer  # noqa: E402
from sas_pipe.rosmsgs import make_reader  # noqa: E402

OPEN_YAW_RAD = math.radians(30)
try:  # the recorder's door geometry (truth only; the featurizer never uses it)
    from sas_pipe.record.world import DOOR_HEIGHT_M, DOOR_WIDTH_M, PANEL_GAP_M
except ImportError:  # pragma: no cover
    DOOR_WIDTH_M, DOOR_HEIGHT_M, PANEL_GAP_M = 0.90, 1.20, 0.015


def rot(q) -> np.ndarray:
    """Rotation matrix of a geometry_msgs/Quaternion."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def pose(tf) -> tuple[np.ndarray, np.ndarray]:
    t = tf.transform.translation
    return np.array([t.x, t.y, t.z]), rot(tf.transform.rotation)


def project(p_world, cam, K, width, height):
    """(x, y) normalised to the image, or None when behind the camera or outside the image."""
    t, R = cam
    pc = R.T @ (p_world - t)
    if pc[2] <= 1e-6:
        return None
    u = K[0] * pc[0] / pc[2] + K[2]
    v = K[4] * pc[1] / pc[2] + K[5]
    x, y = (u + 0.5) / width, (v + 0.5) / height
    return (x, y) if 0.0 <= x <= 1.0 and 0.0 <= y <= 1.0 else None


def wall_side(p, door0) -> float:
    """Which side of the door wall (the shut panel's plane) point p is on: +1 or -1."""
    return math.copysign(1.0, float((p - door0[0]) @ door0[1][:, 0]))


def yaw(R) -> float:
    return math.atan2(R[1, 0], R[0, 0])


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def check_log(path: Path, camera: str) -> dict:
    image_topic = C.TOPIC_CAMERA_LEFT_IMAGE if camera == "left" else C.TOPIC_CAMERA_RIGHT_IMAGE
    info_topic = C.TOPIC_CAMERA_LEFT_INFO if camera == "left" else C.TOPIC_CAMERA_RIGHT_INFO
    cam_frame = C.FRAME_CAMERA_LEFT if camera == "left" else C.FRAME_CAMERA_RIGHT
    cfg = FeaturizeConfig(topics={"camera": image_topic})
    programs = [SENSORS["blob"]("door"), SENSORS["blob"]("handle"), SENSORS["sonar_hole"]()]
    fz = StepFeaturizer(programs, cfg.topics)
    frames: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    frame_at_image: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    image_t = None
    K = width = height = None
    door0 = handle0 = side0 = None
    rows = []
    pending = None
    with path.open("rb") as f:
        reader = make_reader(f)
        topics = [*fz.input_topics, C.TOPIC_TF, info_topic]
        for _, channel, message, msg in reader.iter_decoded_messages(topics=topics):
            t = message.log_time
            if pending is not None and t > pending:
                if image_t == pending:  # the blob comes from this step's frame: its poses
                    frame_at_image = dict(frames)
                rows.append(take(fz, frame_at_image, frames, (door0, handle0, side0), K, width, height, cam_frame))
                pending = None
            if channel.topic == C.TOPIC_TF:
                for tf in msg.transforms:
                    frames[tf.child_frame_id] = pose(tf)
                if door0 is None and C.FRAME_DOOR in frames and C.FRAME_HANDLE in frames:
                    door0, handle0 = frames[C.FRAME_DOOR], frames[C.FRAME_HANDLE]
                if side0 is None and door0 is not None and C.FRAME_BASE in frames:
                    side0 = wall_side(frames[C.FRAME_BASE][0], door0)
                continue
            if channel.topic == info_topic:
                K, width, height = list(msg.k), msg.width, msg.height
                continue
            fz.update(channel.topic, msg)
            if channel.topic == image_topic:
                image_t = t
            if channel.topic == fz.topics["segment"]:
                pending = t
        if pending is not None:
            if image_t == pending:
                frame_at_image = dict(frames)
            rows.append(take(fz, frame_at_image, frames, (door0, handle0, side0), K, width, height, cam_frame))
    return summarise(path, rows)


def take(fz, at_image, now, shut, K, width, height, cam_frame) -> dict:
    feats = fz.features()
    row = {"segment": fz.segment}
    for name, frame in (("door", C.FRAME_DOOR), ("handle", C.FRAME_HANDLE)):
        blob = feats[f"s.blob.{name}.x"], feats[f"s.blob.{name}.y"]
        pred = None
        if K is not None and cam_frame in at_image and frame in at_image:
            pred = project(at_image[frame][0], at_image[cam_frame], K, width, height)
        row[name] = (None if blob[0] is None else blob, pred)
    # Is any part of the door panel in view (a 9 x 9 grid over its face, occlusion ignored)?
    row["panel_in_view"] = None
    if K is not None and cam_frame in at_image and C.FRAME_DOOR in at_image:
        p, R = at_image[C.FRAME_DOOR]
        half_w, half_h = DOOR_WIDTH_M / 2 - PANEL_GAP_M, DOOR_HEIGHT_M / 2
        row["panel_in_view"] = any(
            project(p + R[:, 1] * a * half_w + R[:, 2] * b * half_h, at_image[cam_frame], K,
                    width, height) is not None
            for a in np.linspace(-1, 1, 9) for b in np.linspace(-1, 1, 9))
    door0, handle0, side0 = shut
    row["doorway_bearing"] = row["opening_bearing"] = None
    if door0 is not None and C.FRAME_DOOR in now and C.FRAME_BASE in now:
        p_door, R_door = now[C.FRAME_DOOR]
        if abs(wrap(yaw(R_door) - yaw(door0[1]))) > OPEN_YAW_RAD:
            # The latch side is where the handle is, along the panel's width axis (local y).
            side = math.copysign(1.0, float((handle0[0] - door0[0]) @ door0[1][:, 1]))
            jamb = door0[0] + door0[1][:, 1] * side * DOOR_WIDTH_M / 2
            free_edge = p_door + R_door[:, 1] * side * (DOOR_WIDTH_M / 2 - PANEL_GAP_M)
            tb, Rb = now[C.FRAME_BASE]
            # Before the base crosses the wall plane the open part is ahead; after, the robot
            # looks back at the doorway it came through (its centre is the truth then).
            in_room = wall_side(tb, door0) == side0
            key, target = (("opening_bearing", (jamb + free_edge) / 2) if in_room
                           else ("doorway_bearing", door0[0]))
            d = Rb.T @ (target - tb)
            row[key] = math.atan2(d[1], d[0])
    row["hole"] = feats["s.sonar_hole.angle_center"]
    return row


def summarise(path: Path, rows: list[dict]) -> dict:
    out = {"log": path.name, "steps": len(rows)}
    for name in ("door", "handle"):
        errs, cases = [], {"both": 0, "blob_only": 0, "pred_only": 0, "neither": 0}
        for r in rows:
            blob, pred = r[name]
            if blob is not None and pred is not None:
                cases["both"] += 1
                errs.append(100 * math.hypot(blob[0] - pred[0], blob[1] - pred[1]))
            elif blob is not None:
                cases["blob_only"] += 1
            elif pred is not None:
                cases["pred_only"] += 1
            else:
                cases["neither"] += 1
        if name == "door":
            cases["blob_only_panel_in_view"] = sum(
                1 for r in rows if r["door"][0] is not None and r["door"][1] is None
                and r["panel_in_view"])
            cases["null_panel_in_view"] = sum(
                1 for r in rows if r["door"][0] is None and r["panel_in_view"])
        missing = {}
        for r in rows:
            if r[name][0] is None and r[name][1] is not None:
                missing[r["segment"]] = missing.get(r["segment"], 0) + 1
        cases["projection_only_by_segment"] = missing
        out[name] = {"median_err_pct_width": statistics.median(errs) if errs else None,
                     "p90_err_pct_width": float(np.percentile(errs, 90)) if errs else None,
                     **cases}
    for key in ("opening_bearing", "doorway_bearing"):
        hole = [(r["hole"], r[key]) for r in rows if r[key] is not None]
        seen = [abs(wrap(h - b)) for h, b in hole if h is not None]
        out[key] = {"open_steps": len(hole), "hole_seen": len(seen),
                    "median_err_deg": math.degrees(statistics.median(seen)) if seen else None,
                    "p90_err_deg": math.degrees(float(np.percentile(seen, 90))) if seen else None}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", type=Path, nargs="+")
    ap.add_argument("--camera", choices=("left", "right"), default="left")
    args = ap.parse_args()
    logs = [q for p in args.paths for q in (sorted((p / C.LOGS_DIR).glob("*.mcap"))
                                             if p.is_dir() else [p])]
    for log in logs:
        r = check_log(log, args.camera)
        d, h = r["door"], r["handle"]
        fmt = lambda v: "n/a" if v is None else f"{v:.2f}"  # noqa: E731
        print(f"{r['log']}: {r['steps']} steps")
        for name, v in (("door", d), ("handle", h)):
            print(f"  {name} blob vs projected TF origin: median {fmt(v['median_err_pct_width'])} %"
                  f" of width (p90 {fmt(v['p90_err_pct_width'])} %) over {v['both']} steps; "
                  f"visible in both {v['both']}, blob only {v['blob_only']}, projection only "
                  f"{v['pred_only']} {v['projection_only_by_segment']}, neither {v['neither']}")
        print(f"  door: blob seen with its centre out of view but part of the panel in view: "
              f"{d['blob_only_panel_in_view']} of {d['blob_only']}; blob null while part of the "
              f"panel is in view: {d['null_panel_in_view']}")
        for key, what in (("opening_bearing", "open part of the doorway ahead (base in the room)"),
                          ("doorway_bearing", "doorway centre behind (base through the wall)")):
            s = r[key]
            print(f"  sonar hole centre vs bearing of the {what} (door open: {s['open_steps']} "
                  f"steps, hole seen in {s['hole_seen']}): median {fmt(s['median_err_deg'])} "
                  f"deg, p90 {fmt(s['p90_err_deg'])} deg")


if __name__ == "__main__":
    main()

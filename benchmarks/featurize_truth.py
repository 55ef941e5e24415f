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
- the sonar hole's centre bearing against the true doorway bearing from the base, once the
  door is open (its yaw more than 45 degrees from the shut pose); the doorway's centre is the
  door frame's position while shut (first step).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sas_pipe import constants as C  # noqa: E402
from sas_pipe.abstractions.config import FeaturizeConfig  # noqa: E402
from sas_pipe.abstractions.registry import SENSORS  # noqa: E402
from sas_pipe.abstractions.step import StepFeaturizer  # noqa: E402
from sas_pipe.rosmsgs import make_reader  # noqa: E402

OPEN_YAW_RAD = math.radians(45)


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
    door0 = None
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
                rows.append(take(fz, frame_at_image, frames, door0, K, width, height, cam_frame))
                pending = None
            if channel.topic == C.TOPIC_TF:
                for tf in msg.transforms:
                    frames[tf.child_frame_id] = pose(tf)
                if door0 is None and C.FRAME_DOOR in frames:
                    door0 = frames[C.FRAME_DOOR]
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
            rows.append(take(fz, frame_at_image, frames, door0, K, width, height, cam_frame))
    return summarise(path, rows)


def take(fz, at_image, now, door0, K, width, height, cam_frame) -> dict:
    feats = fz.features()
    row = {"segment": fz.segment}
    for name, frame in (("door", C.FRAME_DOOR), ("handle", C.FRAME_HANDLE)):
        blob = feats[f"s.blob.{name}.x"], feats[f"s.blob.{name}.y"]
        pred = None
        if K is not None and cam_frame in at_image and frame in at_image:
            pred = project(at_image[frame][0], at_image[cam_frame], K, width, height)
        row[name] = (None if blob[0] is None else blob, pred)
    if door0 is not None and C.FRAME_DOOR in now and C.FRAME_BASE in now:
        opened = abs(wrap(yaw(now[C.FRAME_DOOR][1]) - yaw(door0[1]))) > OPEN_YAW_RAD
        tb, Rb = now[C.FRAME_BASE]
        d = Rb.T @ (door0[0] - tb)
        row["doorway_bearing"] = math.atan2(d[1], d[0]) if opened else None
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
        out[name] = {"median_err_pct_width": statistics.median(errs) if errs else None,
                     "p90_err_pct_width": float(np.percentile(errs, 90)) if errs else None,
                     **cases}
    hole = [(r["hole"], r["doorway_bearing"]) for r in rows if r.get("doorway_bearing") is not None]
    seen = [abs(wrap(h - b)) for h, b in hole if h is not None]
    out["hole"] = {"open_steps": len(hole), "hole_seen": len(seen),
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
        d, h, s = r["door"], r["handle"], r["hole"]
        fmt = lambda v: "n/a" if v is None else f"{v:.2f}"  # noqa: E731
        print(f"{r['log']}: {r['steps']} steps")
        for name, v in (("door", d), ("handle", h)):
            print(f"  {name} blob vs projected TF origin: median {fmt(v['median_err_pct_width'])} %"
                  f" of width (p90 {fmt(v['p90_err_pct_width'])} %) over {v['both']} steps; "
                  f"visible in both {v['both']}, blob only {v['blob_only']}, projection only "
                  f"{v['pred_only']}, neither {v['neither']}")
        print(f"  sonar hole vs doorway bearing (door open, {s['open_steps']} steps, hole seen "
              f"{s['hole_seen']}): median {fmt(s['median_err_deg'])} deg, "
              f"p90 {fmt(s['p90_err_deg'])} deg")


if __name__ == "__main__":
    main()

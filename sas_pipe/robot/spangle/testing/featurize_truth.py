"""Featurize against the simulator's truth on recorded logs (the issue's "must show" item 2).

Used by tests/abstractions/test_real_log.py and tests/abstractions/test_real_log.py. For a log:
replays it through the same StepFeaturizer the stage uses (programs blob[door],
blob[handle], sonar_hole) and, from the log's /tf and camera_info (the recorder's true poses,
which the featurizer itself never reads), computes per control step:

- the door's true position (the origin of the TF frame `door`, the panel's centre) projected
  through the camera (pinhole K, frame camera_*_optical, ROS pixel convention: pixel i's centre
  at u = i), against the door blob's centroid: median image distance in % of the image width
  over the demonstration (target < 5 %); the same for the handle's pivot;
- the door blob's centroid against the centroid of the panel's face projected and clipped to
  the image (near the door only part of the panel is in view, and the blob can only be the
  visible part);
- visibility: the blob is null exactly when the projected point is outside the image or behind
  the camera (counts of the four cases; disagreements are reported, not hidden);
- the sonar hole's centre bearing against the true bearing, from the base, of the open part of
  the doorway once the door is open (its yaw more than 30 degrees from the shut pose): the
  midpoint between the latch-side jamb and the panel's free edge, which are what the two jamb
  echoes of the hole are (the panel still blocks the hinge side), while the base is still in
  the room; once the base has crossed the wall plane, against the bearing of the doorway's
  centre (the panel centre while shut) it came through. The door frame `door` is the panel's
  centre; the jamb and free edge follow from the recorder's door width (sas_pipe.robot.spangle.world).
  (The sonar hole per phase of going through the doorway, in the room, in it and past the
  wall, against the passage's aim point: tests/abstractions/sonar_truth.py.)
"""

from __future__ import annotations

import math
import statistics
from pathlib import Path

import numpy as np

from sas_pipe import constants as C
from sas_pipe.programs.registry import SENSORS
from sas_pipe.programs.step import StepFeaturizer
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing.messages import make_reader
from sas_pipe.robot.spangle.topics import DEFAULT_TOPICS

OPEN_YAW_RAD = math.radians(30)
try:  # the recorder's door geometry (truth only; the featurizer never uses it)
    from sas_pipe.robot.spangle.world import DOOR_HEIGHT_M, DOOR_WIDTH_M, PANEL_GAP_M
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


def pixel(p_world, cam, K):
    """(u + 0.5, v + 0.5) of a world point (pixel i spans [i, i+1)), or None behind the camera."""
    t, R = cam
    pc = R.T @ (p_world - t)
    if pc[2] <= 1e-6:
        return None
    return (K[0] * pc[0] / pc[2] + K[2] + 0.5, K[4] * pc[1] / pc[2] + K[5] + 0.5)


def clip(poly, width, height):
    """Sutherland-Hodgman: a polygon [(x, y)] clipped to the image [0, width] x [0, height]."""
    edges = [(0, 0.0, 1), (0, float(width), -1), (1, 0.0, 1), (1, float(height), -1)]
    for axis, bound, sign in edges:
        out = []
        for i, cur in enumerate(poly):
            prev = poly[i - 1]
            cin, pin = sign * (cur[axis] - bound) >= 0, sign * (prev[axis] - bound) >= 0
            if cin != pin:
                f = (bound - prev[axis]) / (cur[axis] - prev[axis])
                out.append((prev[0] + f * (cur[0] - prev[0]), prev[1] + f * (cur[1] - prev[1])))
            if cin:
                out.append(cur)
        poly = out
        if not poly:
            break
    return poly


def polygon_centroid(poly):
    a = cx = cy = 0.0
    for i, (x0, y0) in enumerate(poly):
        x1, y1 = poly[(i + 1) % len(poly)]
        c = x0 * y1 - x1 * y0
        a, cx, cy = a + c, cx + (x0 + x1) * c, cy + (y0 + y1) * c
    if abs(a) < 1e-9:
        return None
    return cx / (3 * a), cy / (3 * a)


def visible_panel_centroid(door, cam, K, width, height):
    """Centroid (image-normalised) of the door panel's face projected and clipped to the image:
    where the blob's centroid should be when only part of the panel is in view (occlusion by
    the arm or handle ignored). None if any corner is behind the camera or nothing is in view."""
    p, R = door
    half_w, half_h = DOOR_WIDTH_M / 2 - PANEL_GAP_M, DOOR_HEIGHT_M / 2
    corners = [pixel(p + R[:, 1] * a * half_w + R[:, 2] * b * half_h, cam, K)
               for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    if any(c is None for c in corners):
        return None
    poly = clip(corners, width, height)
    c = polygon_centroid(poly) if len(poly) >= 3 else None
    return None if c is None else (c[0] / width, c[1] / height)


def yaw(R) -> float:
    return math.atan2(R[1, 0], R[0, 0])


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def check_log(path: Path, camera: str) -> dict:
    image_topic = SC.TOPIC_CAMERA_LEFT_IMAGE if camera == "left" else SC.TOPIC_CAMERA_RIGHT_IMAGE
    info_topic = SC.TOPIC_CAMERA_LEFT_INFO if camera == "left" else SC.TOPIC_CAMERA_RIGHT_INFO
    cam_frame = SC.FRAME_CAMERA_LEFT if camera == "left" else SC.FRAME_CAMERA_RIGHT
    programs = [SENSORS["blob"]("door"), SENSORS["blob"]("handle"), SENSORS["sonar_hole"]()]
    fz = StepFeaturizer(programs, {**DEFAULT_TOPICS, "camera": image_topic})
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
                if door0 is None and SC.FRAME_DOOR in frames and SC.FRAME_HANDLE in frames:
                    door0, handle0 = frames[SC.FRAME_DOOR], frames[SC.FRAME_HANDLE]
                if side0 is None and door0 is not None and SC.FRAME_BASE in frames:
                    side0 = wall_side(frames[SC.FRAME_BASE][0], door0)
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
    for name, frame in (("door", SC.FRAME_DOOR), ("handle", SC.FRAME_HANDLE)):
        blob = feats[f"s.blob.{name}.x"], feats[f"s.blob.{name}.y"]
        pred = None
        if K is not None and cam_frame in at_image and frame in at_image:
            pred = project(at_image[frame][0], at_image[cam_frame], K, width, height)
        row[name] = (None if blob[0] is None else blob, pred)
    row["door_visible_centroid"] = None
    if K is not None and cam_frame in at_image and SC.FRAME_DOOR in at_image:
        row["door_visible_centroid"] = visible_panel_centroid(
            at_image[SC.FRAME_DOOR], at_image[cam_frame], K, width, height)
    row["size"] = (width, height)
    # Is any part of the door panel in view (a 9 x 9 grid over its face, occlusion ignored)?
    row["panel_in_view"] = None
    if K is not None and cam_frame in at_image and SC.FRAME_DOOR in at_image:
        p, R = at_image[SC.FRAME_DOOR]
        half_w, half_h = DOOR_WIDTH_M / 2 - PANEL_GAP_M, DOOR_HEIGHT_M / 2
        row["panel_in_view"] = any(
            project(p + R[:, 1] * a * half_w + R[:, 2] * b * half_h, at_image[cam_frame], K,
                    width, height) is not None
            for a in np.linspace(-1, 1, 9) for b in np.linspace(-1, 1, 9))
    door0, handle0, side0 = shut
    row["doorway_bearing"] = row["opening_bearing"] = None
    if door0 is not None and SC.FRAME_DOOR in now and SC.FRAME_BASE in now:
        p_door, R_door = now[SC.FRAME_DOOR]
        if abs(wrap(yaw(R_door) - yaw(door0[1]))) > OPEN_YAW_RAD:
            # The latch side is where the handle is, along the panel's width axis (local y).
            side = math.copysign(1.0, float((handle0[0] - door0[0]) @ door0[1][:, 1]))
            jamb = door0[0] + door0[1][:, 1] * side * DOOR_WIDTH_M / 2
            free_edge = p_door + R_door[:, 1] * side * (DOOR_WIDTH_M / 2 - PANEL_GAP_M)
            tb, Rb = now[SC.FRAME_BASE]
            # Before the base crosses the wall plane the open part is ahead; after, the robot
            # looks back at the doorway it came through (its centre is the truth then).
            in_room = wall_side(tb, door0) == side0
            key, target = (("opening_bearing", (jamb + free_edge) / 2) if in_room
                           else ("doorway_bearing", door0[0]))
            d = Rb.T @ (target - tb)
            row[key] = math.atan2(d[1], d[0])
    row["hole"] = feats["s.sonar_hole.angle_center"]
    return row


def err_pct_width(a, b, size) -> float:
    """Image distance between two normalised points, in % of the image width."""
    width, height = size
    return 100 * math.hypot((a[0] - b[0]) * width, (a[1] - b[1]) * height) / width


def summarise(path: Path, rows: list[dict]) -> dict:
    out = {"log": path.name, "steps": len(rows)}
    vis = [err_pct_width(r["door"][0], r["door_visible_centroid"], r["size"]) for r in rows
           if r["door"][0] is not None and r["door_visible_centroid"] is not None]
    out["door_visible"] = {"steps": len(vis),
                           "median_err_pct_width": statistics.median(vis) if vis else None,
                           "p90_err_pct_width": float(np.percentile(vis, 90)) if vis else None}
    for name in ("door", "handle"):
        errs, cases = [], {"both": 0, "blob_only": 0, "pred_only": 0, "neither": 0}
        for r in rows:
            blob, pred = r[name]
            if blob is not None and pred is not None:
                cases["both"] += 1
                errs.append(err_pct_width(blob, pred, r["size"]))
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



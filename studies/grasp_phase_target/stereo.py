"""Could the logged stereo cameras tell the arm where the hub's grasp point is, in joint
angles? Offline, on recorded logs: the handle blob's centroid in the left and right images,
triangulated, through the demonstrator's inverse kinematics, against the simulator's truth.

    python studies/grasp_phase_target/stereo.py LOG.mcap ... [--segment grasp] [--per-frame]
        [--check-table FEATURES_DIR]

Per camera frame of the segment (both images of one time stamp), from the log alone:
- the handle blob in each image (programs/blob_detect.py: `decode_bgr`, `detect_blobs`), its
  centroid (u, v) in pixels (pixel i covers [i, i+1); the pinhole's centres are at integers);
- each camera's ray in the base frame: K^-1 (u, v, 1) with K the logged CameraInfo's P[:, :3],
  rotated and placed by the camera's optical frame in base_link, composed from the URDF's fixed
  joints (data/spangle.urdf: mast_joint, camera_head_joint, camera_<side>_joint) and the
  optical convention (robot/spangle/sensors.py OPTICAL_IN_LINK);
- the 3D point: the midpoint of the two rays' closest approach (and the gap between them);
- the joint targets: `ik`, Demonstrator.ik's formula in the base frame from the arm's
  constants (robot/spangle/robot.py), of that point (hub) and of it moved PREGRASP_BACK_M back
  along base_link's -x (pre: the blob gives no axis; the demonstrator's is the hub's).
The truth, at the same time stamp: the hub's grasp point from the logged /tf (the handle's
frame, GRASP_DEPTH_M along its x axis, in base_link's frame), its pre-grasp point along the
hub's true axis, and the same `ik`. --check-table compares the truth's `ik` minus the logged
joints with a feature table's s.oracle.pose.* columns (run.py's, read from the simulator).

Printed: per joint, the error (estimate - truth) in rad, median and 90th percentile of its
magnitude, and its median (the bias); the same after removing a constant offset of the 3D
point in the base frame (its median over the other logs' frames: leave one log out), per
phase; the 3D error in mm; and the frames where the handle blob is out of view in either image.
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import cv2
import numpy as np

from sas_pipe.closedloop.startstate import read_demo_log
from sas_pipe.data_files import data_path
from sas_pipe.logs import open_log
from sas_pipe.programs.blob_detect import (
    MIN_AREA_PX,
    close_mask,
    colour_mask,
    decode_bgr,
    default_hues,
    detect_blobs,
)
from sas_pipe.robot.spangle import constants as C
from sas_pipe.robot.spangle.demonstrator import GRASP_DEPTH_M, PREGRASP_BACK_M, ik_in_base
from sas_pipe.robot.spangle.sensors import OPTICAL_IN_LINK

ARM = ("shoulder_yaw", "shoulder_pitch", "elbow_pitch", "wrist_roll")
JOINTS = ("q0", "q1", "q2", "wrist")


def rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    """URDF's rpy: R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def camera_in_base(urdf: Path, side: str) -> tuple[np.ndarray, np.ndarray]:
    """(position, rotation) of camera_<side>'s optical frame in base_link, from the URDF's
    chain of fixed joints from base_link to camera_<side>."""
    joints = {j.find("child").get("link"): j for j in ET.parse(urdf).getroot().iter("joint")}
    link, chain = f"camera_{side}", []
    while link != C.FRAME_BASE:
        j = joints[link]
        if j.get("type") != "fixed":
            raise ValueError(f"{j.get('name')} is not fixed: the camera moves on the base")
        chain.append(j)
        link = j.find("parent").get("link")
    pos, rot = np.zeros(3), np.eye(3)
    for j in reversed(chain):
        o = j.find("origin")
        xyz = np.array([float(v) for v in o.get("xyz", "0 0 0").split()])
        rpy = [float(v) for v in o.get("rpy", "0 0 0").split()]
        pos, rot = pos + rot @ xyz, rot @ rpy_matrix(*rpy)
    return pos, rot @ OPTICAL_IN_LINK


def ik(p_base: np.ndarray, wrist: float = 0.0) -> np.ndarray:
    """Demonstrator.ik's formula for a point already in base_link's frame (no simulator)."""
    return ik_in_base(p_base, wrist)


def quat_matrix(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def triangulate(c1, d1, c2, d2) -> tuple[np.ndarray, float]:
    """Midpoint of the closest approach of rays c + t d, and the distance between them."""
    w = c1 - c2
    a, b, c, d, e = d1 @ d1, d1 @ d2, d2 @ d2, d1 @ w, d2 @ w
    den = a * c - b * b
    t1, t2 = (b * e - c * d) / den, (a * e - b * d) / den
    p1, p2 = c1 + t1 * d1, c2 + t2 * d2
    return (p1 + p2) / 2, float(np.linalg.norm(p1 - p2))


def mask_centroid(bgr: np.ndarray) -> tuple[float, float] | None:
    """(u, v) pixels: the centroid of every handle-coloured pixel after the closing (not only
    the largest component: at higher resolutions the closing no longer joins the hub and the
    lever's stub); None below MIN_AREA_PX pixels."""
    mask = close_mask(colour_mask(cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV),
                                  default_hues()["handle"]))
    v, u = np.nonzero(mask)
    return None if len(u) < MIN_AREA_PX else (float(u.mean()), float(v.mean()))


def frames(path: str, segment: str, cams: dict, rate_hz: float, whole_mask: bool = False):
    """Per camera time stamp of `segment` in the log: a dict with the phase, the step, the
    joints, the truth's hub and pre-grasp points in base_link, the blob centroids (u, v) per
    side (None: not in view) and the logged P matrices."""
    topics = {C.TOPIC_SEGMENT: "segment", C.TOPIC_JOINT_STATES: "joints", C.TOPIC_TF: "tf",
              C.TOPIC_CAMERA_LEFT_IMAGE: "left", C.TOPIC_CAMERA_RIGHT_IMAGE: "right",
              C.TOPIC_CAMERA_LEFT_INFO: "info_left", C.TOPIC_CAMERA_RIGHT_INFO: "info_right"}
    by_t: dict[int, dict] = defaultdict(dict)
    with open_log(path) as log:
        for topic, t, msg in log.messages(list(topics)):
            by_t[t][topics[topic]] = msg
    out = []
    for t in sorted(by_t):
        m = by_t[t]
        if "left" not in m or "right" not in m or m.get("segment") is None:
            continue
        if m["segment"].name != segment:
            continue
        js = m["joints"]
        q = np.array([js.position[list(js.name).index(n)] for n in ARM])
        tf = {tr.child_frame_id: tr.transform for tr in m["tf"].transforms}
        bp = tf[C.FRAME_BASE]
        b_pos = np.array([bp.translation.x, bp.translation.y, bp.translation.z])
        b_rot = quat_matrix(bp.rotation)
        h = tf[C.FRAME_HANDLE]
        h_pos = np.array([h.translation.x, h.translation.y, h.translation.z])
        axis = quat_matrix(h.rotation)[:, 0]
        hub = b_rot.T @ (h_pos + axis * GRASP_DEPTH_M - b_pos)
        pre = b_rot.T @ (h_pos + axis * (GRASP_DEPTH_M + PREGRASP_BACK_M) - b_pos)
        uv, P, cam_err = {}, {}, 0.0
        for side in ("left", "right"):
            # the URDF's camera pose against the simulator's (/tf), position in m
            c = tf[f"camera_{side}_optical"]
            c_pos = b_rot.T @ (np.array([c.translation.x, c.translation.y, c.translation.z])
                               - b_pos)
            c_rot = b_rot.T @ quat_matrix(c.rotation)
            cam_err = max(cam_err, float(np.max(np.abs(c_pos - cams[side][0]))),
                          float(np.max(np.abs(c_rot - cams[side][1]))))
            img = decode_bgr(m[side].data)
            if whole_mask:
                uv[side] = mask_centroid(img)
            else:
                blob = detect_blobs(img, ("handle",))["handle"]
                hh, ww = img.shape[:2]
                uv[side] = None if blob is None else (blob.x * ww - 0.5, blob.y * hh - 0.5)
            P[side] = np.asarray(m[f"info_{side}"].p, dtype=float).reshape(3, 4)
        out.append({"t": t, "step": round(t * rate_hz / 1e9), "phase": m["segment"].phase, "q": q,
                    "hub": hub, "pre": pre, "uv": uv, "P": P, "cam_err": cam_err})
    return out


def estimate(f: dict, cams: dict):
    """The triangulated blob point in base_link and the rays' gap (None: out of view)."""
    if f["uv"]["left"] is None or f["uv"]["right"] is None:
        return None, None
    rays = []
    for side in ("left", "right"):
        K, (u, v) = f["P"][side][:, :3], f["uv"][side]
        pos, rot = cams[side]
        rays.append((pos, rot @ np.linalg.solve(K, np.array([u, v, 1.0]))))
    return triangulate(rays[0][0], rays[0][1], rays[1][0], rays[1][1])


def summary(label: str, err: np.ndarray) -> str:
    a = np.abs(err)
    return (f"{label:28s} n {len(err):4d}  |err| median " + " ".join(
        f"{j} {v:.4f}" for j, v in zip(JOINTS, np.median(a, axis=0)))
        + "  p90 " + " ".join(f"{j} {v:.4f}" for j, v in zip(JOINTS, np.percentile(a, 90, axis=0)))
        + "  bias " + " ".join(f"{j} {v:+.4f}" for j, v in zip(JOINTS, np.median(err, axis=0))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("logs", nargs="+")
    ap.add_argument("--segment", default="grasp")
    ap.add_argument("--per-frame", action="store_true")
    ap.add_argument("--whole-mask", action="store_true",
                    help="the centroid of every handle-coloured pixel, not blob_detect's "
                         "largest component")
    ap.add_argument("--check-table", type=Path, default=None,
                    help="a features dir with run.py's s.oracle.pose.* columns")
    args = ap.parse_args()
    urdf = Path(data_path("spangle.urdf"))
    cams = {side: camera_in_base(urdf, side) for side in ("left", "right")}
    for side, (pos, rot) in cams.items():
        print(f"camera {side} optical in base_link: {np.round(pos, 4).tolist()}, z axis "
              f"{np.round(rot[:, 2], 4).tolist()}")
    rows = []   # (log index, phase, est point or None, gap, truth hub, truth pre, q, step, uv)
    cam_err = 0.0
    for k, path in enumerate(args.logs):
        rate = read_demo_log(path).record_config().control_rate_hz
        for f in frames(path, args.segment, cams, rate, args.whole_mask):
            cam_err = max(cam_err, f["cam_err"])
            p, gap = estimate(f, cams)
            rows.append((k, f["phase"], p, gap, f["hub"], f["pre"], f["q"], f["step"], f["uv"]))
    print(f"camera poses from the URDF against /tf's: max |difference| {cam_err:.2e} (m, and "
          "rotation entries)")
    if args.check_table is not None:
        import polars as pl
        worst = 0.0
        for k, path in enumerate(args.logs):
            df = pl.read_parquet(args.check_table / f"{Path(path).stem}.parquet")
            by_step = {s: r for s, r in zip(df["step"].to_list(), df.select(
                [f"s.oracle.pose.hub_{j}" for j in JOINTS]).to_numpy())}
            for r in rows:
                if r[0] == k and r[7] in by_step:
                    worst = max(worst, float(np.max(np.abs(ik(r[4]) - r[6] - by_step[r[7]]))))
        print(f"truth check: ik(/tf's hub point) - logged joints against the table's "
              f"simulator columns: max |difference| {worst:.2e} rad")
    seen = [r for r in rows if r[2] is not None]
    missing = [r for r in rows if r[2] is None]
    print(f"{args.segment}: {len(rows)} stereo frames in {len(args.logs)} logs; handle out of "
          f"view in either image in {len(missing)}")
    for ph in sorted({r[1] for r in rows}):
        n = sum(r[1] == ph for r in rows)
        gone = [r for r in missing if r[1] == ph]
        sides = defaultdict(int)
        for r in gone:
            for s in ("left", "right"):
                sides[s] += r[8][s] is None
        print(f"  {ph}: {len(gone)} of {n} frames out of view (left {sides['left']}, right "
              f"{sides['right']})")
    if not seen:
        return
    d3 = np.array([r[2] - r[4] for r in seen])
    print("3D: estimate - truth hub point, base frame, mm: median " + " ".join(
        f"{a} {v * 1e3:+.1f}" for a, v in zip("xyz", np.median(d3, axis=0)))
        + "; |err| median {:.1f} p90 {:.1f}".format(
            *(np.percentile(np.linalg.norm(d3, axis=1), [50, 90]) * 1e3))
        + f"; rays' gap median {np.median([r[3] for r in seen]) * 1e3:.1f} mm")
    back = np.array([PREGRASP_BACK_M, 0.0, 0.0])
    # the constant offset of the point, from the other logs' frames (leave one log out)
    offsets = {k: np.median(np.array([r[2] - r[4] for r in seen if r[0] != k]).reshape(-1, 3),
                            axis=0) for k in {r[0] for r in seen}}
    spread = np.linalg.norm(d3 - np.median(d3, axis=0), axis=1)
    print("3D: |estimate - truth - its median| mm: median {:.1f} p90 {:.1f}; per axis p90 "
          .format(*(np.percentile(spread, [50, 90]) * 1e3))
          + " ".join(f"{a} {v * 1e3:.1f}" for a, v in
                     zip("xyz", np.percentile(np.abs(d3 - np.median(d3, axis=0)), 90, axis=0))))
    # the held estimate: the mean of the triangulated points of the segment so far (the hub
    # does not move in the base frame while the base stands), held where out of view
    held, mean = [], {}
    for r in rows:
        k = r[0]
        if r[2] is not None:
            n, s = mean.get(k, (0, np.zeros(3)))
            mean[k] = (n + 1, s + r[2])
        if k in mean:
            held.append((*r[:2], mean[k][1] / mean[k][0], *r[3:]))
    # the first estimate: the segment's first frame in view (the arm still stowed, the hub
    # whole in both images), held for the rest of the segment
    first, at = [], {}
    for r in rows:
        if r[2] is not None and r[0] not in at:
            at[r[0]] = r[2]
        if r[0] in at:
            first.append((*r[:2], at[r[0]], *r[3:]))
    print(f"held estimates: {len(held)} of {len(rows)} frames have one (after the first in "
          "view)")
    e3 = np.array([r[2] - r[4] for r in first])
    print("first estimate, 3D error mm: median " + " ".join(
        f"{a} {v * 1e3:+.1f}" for a, v in zip("xyz", np.median(e3, axis=0)))
        + "; per log " + "; ".join(" ".join(f"{v * 1e3:+.0f}" for v in at[k] - next(
            r[4] for r in rows if r[0] == k and r[2] is not None)) for k in sorted(at)))
    # the first estimate's constant offset: the median of the other logs' first estimates' errors
    firsts = {k: at[k] - next(r[4] for r in rows if r[0] == k and r[2] is not None) for k in at}
    offsets_first = {k: np.median(np.array([v for j, v in firsts.items() if j != k])
                                  .reshape(-1, 3), axis=0) for k in at}
    print("first estimate minus the other logs' offset, per log, mm: " + "; ".join(
        " ".join(f"{v * 1e3:+.1f}" for v in firsts[k] - offsets_first[k]) for k in sorted(at)))
    for ph in ["all", *sorted({r[1] for r in seen})]:
        sel = [r for r in seen if ph == "all" or r[1] == ph]
        hel = [r for r in held if ph == "all" or r[1] == ph]
        fir = [r for r in first if ph == "all" or r[1] == ph]
        print(summary(f"{ph} hub first", np.array([ik(r[2]) - ik(r[4]) for r in fir])))
        print(summary(f"{ph} hub first corrected",
                      np.array([ik(r[2] - offsets_first[r[0]]) - ik(r[4]) for r in fir])))
        print(summary(f"{ph} pre first corrected",
                      np.array([ik(r[2] - offsets_first[r[0]] - back) - ik(r[5]) for r in fir])))
        print(summary(f"{ph} hub held", np.array([ik(r[2]) - ik(r[4]) for r in hel])))
        print(summary(f"{ph} hub held corrected",
                      np.array([ik(r[2] - offsets[r[0]]) - ik(r[4]) for r in hel])))
        print(summary(f"{ph} pre held corrected",
                      np.array([ik(r[2] - offsets[r[0]] - back) - ik(r[5]) for r in hel])))
        e_hub = np.array([ik(r[2]) - ik(r[4]) for r in sel])
        e_pre = np.array([ik(r[2] - back) - ik(r[5]) for r in sel])
        e_hub_c = np.array([ik(r[2] - offsets[r[0]]) - ik(r[4]) for r in sel])
        e_pre_c = np.array([ik(r[2] - offsets[r[0]] - back) - ik(r[5]) for r in sel])
        print(summary(f"{ph} hub raw", e_hub))
        print(summary(f"{ph} hub offset-corrected", e_hub_c))
        print(summary(f"{ph} pre raw", e_pre))
        print(summary(f"{ph} pre offset-corrected", e_pre_c))
    print("offset (leave-one-out medians), mm: " + "; ".join(
        " ".join(f"{v * 1e3:+.1f}" for v in o) for o in list(offsets.values())[:3]) + " ...")
    if args.per_frame:
        for r in rows:
            est = "out of view" if r[2] is None else " ".join(
                f"{v:+.3f}" for v in ik(r[2]) - ik(r[4]))
            print(f"  log {r[0]} step {r[7]} {r[1]} {est}")


if __name__ == "__main__":
    main()

"""The sonar hole against the doorway's true geometry, per phase of going through it (was
benchmarks/sonar_hole_truth.py; its test is tests/abstractions/test_real_log.py).

For every control step with the door open (its yaw more than 30 degrees from the shut pose,
from /tf), the truth is the open passage the sonar can see: its right and left edges are the
latch-side jamb and the door panel's free edge (the panel still blocks the hinge side), from
the /tf door pose and the recorder's door geometry (sas_pipe.robot.spangle.world), which featurize
never reads. The true bearing is that passage's aim point through the same construction the
program reports (`sonar_hole.hole_geometry`: the passage's centre while it is at least half
its width ahead, then a point that stays that far ahead along its normal).

Phases, by the signed distance s of the base's centre from the wall's centre plane along the
doorway's normal (negative on the start side): "room" while no part of the base is in the
wall (s < -(wall thickness / 2 + base half-length)), "doorway" while it overlaps the wall,
"past" beyond. `sonar_hole_errors(log, ...)` returns per phase the steps with the door open,
those with a hole reported, the median and p90 of |reported angle_center - true bearing| and
of the jamb bearings against the true edges (deg); the steps at which a reported jamb bearing
jumps by more than 45 degrees (an identity switch); and the holes reported with the door not
open.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from sas_pipe import constants as C
from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.logs import open_log
from sas_pipe.programs.registry import SENSORS
from sas_pipe.programs.sensors.sonar_hole import hole_geometry
from sas_pipe.programs.sonar_ring import wrap
from sas_pipe.programs.step import StepFeaturizer
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.world import DOOR_WIDTH_M, PANEL_GAP_M, WALL_THICKNESS_M

OPEN_YAW_RAD = math.radians(30)
BASE_HALF_LENGTH_M = 0.22   # data/spangle.urdf: base_link is a 0.44 x 0.30 m box
PHASES = ("room", "doorway", "past")
JUMP_RAD = math.radians(45)


def rotation(q) -> np.ndarray:
    """Rotation matrix of a geometry_msgs/Quaternion."""
    return Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()


def yaw(R) -> float:
    return math.atan2(R[1, 0], R[0, 0])


def log_steps(path: Path) -> list[dict]:
    """Per control step: phase (None: door not open), true and reported bearings (rad)."""
    fz = StepFeaturizer([SENSORS["sonar_hole"]()], FeaturizeConfig().topics)
    clock = fz.topics["segment"]
    frames: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    first: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    rows, pending = [], None

    def take() -> None:
        feats = fz.features()
        fz.end_step()
        row = {"phase": None, "hole": feats["s.sonar_hole.angle_center"],
               "right": feats["s.sonar_hole.angle_right"],
               "left": feats["s.sonar_hole.angle_left"]}
        rows.append(row)
        if SC.FRAME_DOOR not in first or SC.FRAME_BASE not in first:
            return
        (d0, R0), (b0, _) = first[SC.FRAME_DOOR], first[SC.FRAME_BASE]
        pd, Rd = frames[SC.FRAME_DOOR]
        tb, Rb = frames[SC.FRAME_BASE]
        if abs(wrap(yaw(Rd) - yaw(R0))) <= OPEN_YAW_RAD:
            return
        normal = R0[:, 0] * -math.copysign(1.0, float((b0 - d0) @ R0[:, 0]))  # through it
        s = float((tb - d0) @ normal)
        inside = WALL_THICKNESS_M / 2 + BASE_HALF_LENGTH_M
        row["phase"] = "room" if s < -inside else ("doorway" if s <= inside else "past")
        hinge_side = math.copysign(1.0, float((pd - d0) @ R0[:, 1]))  # the panel swings there
        latch = d0 - R0[:, 1] * hinge_side * DOOR_WIDTH_M / 2
        edge = pd - Rd[:, 1] * hinge_side * (DOOR_WIDTH_M / 2 - PANEL_GAP_M)
        right_dir = np.array([normal[1], -normal[0], 0.0])
        right, left = (latch, edge) if (latch - d0) @ right_dir > 0 else (edge, latch)
        pr, pl = (Rb.T @ (p - tb) for p in (right, left))
        truth = hole_geometry((pr[0], pr[1]), (pl[0], pl[1]))
        row.update(truth=truth.angle_center, truth_right=truth.angle_right,
                   truth_left=truth.angle_left)

    with open_log(path) as log:
        for topic, t_ns, msg in log.messages([*fz.input_topics, C.TOPIC_TF]):
            if pending is not None and t_ns > pending:
                take()
                pending = None
            if topic == C.TOPIC_TF:
                for tf in msg.transforms:
                    tr = tf.transform.translation
                    frames[tf.child_frame_id] = (np.array([tr.x, tr.y, tr.z]),
                                                 rotation(tf.transform.rotation))
                    first.setdefault(tf.child_frame_id, frames[tf.child_frame_id])
                continue
            fz.update(topic, msg)
            if topic == clock:
                pending = t_ns
    if pending is not None:
        take()
    return rows


def _stats(errors: list[float]) -> dict:
    deg = [math.degrees(e) for e in errors]
    return {"median_deg": float(np.median(deg)) if deg else None,
            "p90_deg": float(np.percentile(deg, 90)) if deg else None}


def summarise(rows: list[dict]) -> dict:
    out = {}
    for phase in PHASES:
        mine = [r for r in rows if r["phase"] == phase]
        seen = [r for r in mine if r["hole"] is not None]
        out[phase] = {
            "open_steps": len(mine), "seen": len(seen),
            "center": _stats([abs(wrap(r["hole"] - r["truth"])) for r in seen]),
            "jambs": _stats([abs(wrap(r[k] - r[f"truth_{k}"])) for r in seen
                             for k in ("right", "left")]),
        }
    jumps = dict.fromkeys((*PHASES, "door not open"), 0)
    for a, b in itertools.pairwise(rows):
        if a["hole"] is not None and b["hole"] is not None and any(
                abs(wrap(b[k] - a[k])) > JUMP_RAD for k in ("right", "left")):
            jumps[b["phase"] or "door not open"] += 1
    out["jamb_jumps"] = jumps
    out["seen_door_not_open"] = sum(1 for r in rows if r["phase"] is None
                                    and r["hole"] is not None)
    return out


def sonar_hole_errors(*logs: Path) -> dict:
    """The figures over the logs given, pooled."""
    return summarise([r for log in logs for r in log_steps(Path(log))])

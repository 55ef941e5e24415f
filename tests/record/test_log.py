"""The recorded log: every message decodes, the segments, the cameras against the geometry,
metadata, attachments, and byte-for-byte determinism."""

from __future__ import annotations

import colorsys
import itertools
import json
import math
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sas_pipe import constants as C
from sas_pipe.record.config import RecordConfig
from sas_pipe.robot.spangle import constants as SC

from .conftest import DecodedLog, record_bytes

CONTROL_TOPICS = [SC.TOPIC_JOINT_STATES, SC.TOPIC_SONAR, SC.TOPIC_CMD_VEL, SC.TOPIC_ARM_COMMAND,
                  SC.TOPIC_CONTACTS, SC.TOPIC_SEGMENT, C.TOPIC_TF]
CAMERA_TOPICS = [SC.TOPIC_CAMERA_LEFT_IMAGE, SC.TOPIC_CAMERA_RIGHT_IMAGE, SC.TOPIC_CAMERA_LEFT_INFO,
                 SC.TOPIC_CAMERA_RIGHT_INFO]


def test_every_topic_present_with_its_count(full_log: DecodedLog):
    steps = int(full_log.meta["steps"])
    assert set(full_log.messages) == set(SC.TOPIC_TYPES)
    for topic in CONTROL_TOPICS:
        times = [t for t, _ in full_log.messages[topic]]
        assert times == [round(k / 20 * 1e9) for k in range(steps)], topic
    for topic in CAMERA_TOPICS:
        times = [t for t, _ in full_log.messages[topic]]
        assert times == [round(k / 20 * 1e9) for k in range(0, steps, 2)], topic


def test_header_stamps_equal_log_time(full_log: DecodedLog):
    for topic, msgs in full_log.messages.items():
        for t, msg in msgs[:50]:
            hdr = msg.transforms[0].header if topic == C.TOPIC_TF else getattr(msg, "header", None)
            if hdr is not None:
                assert hdr.stamp.sec * 1_000_000_000 + hdr.stamp.nanosec == t + full_log.start_ns


def test_message_contents(full_log: DecodedLog):
    _, js = full_log.messages[SC.TOPIC_JOINT_STATES][0]
    assert list(js.name) == list(SC.WHEEL_JOINTS + SC.ARM_JOINTS + (SC.WRIST_JOINT,) + SC.FINGER_JOINTS)
    assert len(js.position) == len(js.velocity) == len(js.effort) == len(js.name)
    _, scan = full_log.messages[SC.TOPIC_SONAR][0]
    assert len(scan.ranges) == SC.SONAR_COUNT and scan.header.frame_id == SC.FRAME_BASE
    assert scan.angle_min == 0.0 and math.isclose(scan.angle_increment, 2 * math.pi / 24,
                                                  rel_tol=1e-6)
    assert scan.range_max == SC.SONAR_MAX_RANGE_M
    assert all(scan.range_min <= r <= scan.range_max or math.isinf(r) for r in scan.ranges)
    _, arm = full_log.messages[SC.TOPIC_ARM_COMMAND][0]
    assert list(arm.name) == list(SC.ARM_COMMAND_NAMES)
    assert len(arm.position) == len(arm.velocity) == 5
    _, con = full_log.messages[SC.TOPIC_CONTACTS][0]
    assert list(con.name) == list(SC.CONTACT_SENSORS)
    _, tf = full_log.messages[C.TOPIC_TF][0]
    assert {x.child_frame_id for x in tf.transforms} == {
        SC.FRAME_BASE, SC.FRAME_DOOR, SC.FRAME_HANDLE, SC.FRAME_WRIST, SC.FRAME_CAMERA_LEFT,
        SC.FRAME_CAMERA_RIGHT}
    assert {x.header.frame_id for x in tf.transforms} == {SC.FRAME_WORLD}


def test_commands_respect_the_limits(full_log: DecodedLog):
    for _, tw in full_log.messages[SC.TOPIC_CMD_VEL]:
        assert abs(tw.linear.x) <= SC.BASE_SPEED_LIMIT_M_S + 1e-9
        assert abs(tw.angular.z) <= SC.BASE_TURN_LIMIT_RAD_S + 1e-9
    lim = [SC.ARM_VELOCITY_LIMIT_RAD_S[n] for n in SC.ARM_JOINTS + (SC.WRIST_JOINT,)]
    for _, arm in full_log.messages[SC.TOPIC_ARM_COMMAND]:
        for v, l in zip(arm.velocity[:4], lim):
            assert abs(v) <= l + 1e-9
        assert abs(arm.velocity[4]) <= SC.GRIPPER_VELOCITY_LIMIT_M_S + 1e-9
        for q, name in zip(arm.position[:4], SC.ARM_JOINTS + (SC.WRIST_JOINT,)):
            lo, hi = SC.ARM_JOINT_LIMITS_RAD[name]
            assert lo <= q <= hi
        assert SC.GRIPPER_OPENING_LIMITS_M[0] <= arm.position[4] <= SC.GRIPPER_OPENING_LIMITS_M[1]


def test_segment_sequence(full_log: DecodedLog):
    """The six segments in order, contiguous, each >= 40 steps, matching the metadata."""
    assert full_log.meta["success"] == "true"
    seq = [(msg.index, msg.name) for _, msg in full_log.messages[SC.TOPIC_SEGMENT]]
    assert all(name == SC.SEGMENTS[i] for i, name in seq)
    idx = [i for i, _ in seq]
    assert idx[0] == 0 and idx[-1] == 5 and all(b - a in (0, 1) for a, b in itertools.pairwise(idx))
    spans = full_log.segments
    assert [s[0] for s in spans] == list(SC.SEGMENTS)
    for (name, first, last), i in zip(spans, range(6)):
        assert last - first + 1 >= 40
        assert idx[first:last + 1] == [i] * (last - first + 1)
    assert spans[-1][2] == len(idx) - 1


def _tf_at(full_log: DecodedLog, t_ns: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    step = round(t_ns / 5e7)
    _, tf = full_log.messages[C.TOPIC_TF][step]
    stamp = tf.transforms[0].header.stamp
    assert stamp.nanosec + stamp.sec * 10**9 == t_ns + full_log.start_ns
    return {x.child_frame_id: (
        np.array([x.transform.translation.x, x.transform.translation.y, x.transform.translation.z]),
        Rotation.from_quat([x.transform.rotation.x, x.transform.rotation.y, x.transform.rotation.z,
                            x.transform.rotation.w]).as_matrix()) for x in tf.transforms}


def test_physics_of_the_turn_and_push(full_log: DecodedLog):
    """The handle turns while the fingers hold it (contact, beam), and the door opens in push."""
    spans = {s[0]: s for s in full_log.segments}
    _, first, last = spans["turn"]
    c0, c1 = (full_log.messages[C.TOPIC_TF][k][0] for k in (first, last))
    r0, r1 = (_tf_at(full_log, t)[SC.FRAME_HANDLE][1] for t in (c0, c1))
    turned = Rotation.from_matrix(r0.T @ r1).magnitude()
    assert turned >= math.pi / 4 - 0.02
    for k in range(first, last + 1):
        con = full_log.messages[SC.TOPIC_CONTACTS][k][1]
        assert con.gripper_touch and con.gripper_beam
    door0 = _tf_at(full_log, full_log.messages[C.TOPIC_TF][spans["push"][1]][0])[SC.FRAME_DOOR][1]
    door1 = _tf_at(full_log, full_log.messages[C.TOPIC_TF][-1][0])[SC.FRAME_DOOR][1]
    assert Rotation.from_matrix(door0.T @ door1).magnitude() > 0.9
    assert Rotation.from_matrix(door0).magnitude() < 0.01     # shut until the push


def _hue_mask(rgb: np.ndarray, colour: tuple[float, float, float]) -> np.ndarray:
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV_FULL).astype(float)
    want = colorsys.rgb_to_hsv(*colour)[0] * 256
    dh = np.abs((hsv[..., 0] - want + 128) % 256 - 128)
    return (dh < 12) & (hsv[..., 1] > 100) & (hsv[..., 2] > 40)


def _project(info, pose, point) -> tuple[float, float, float]:
    pos, rot = pose
    xc = rot.T @ (point - pos)
    k = np.array(info.k).reshape(3, 3)
    return k[0, 0] * xc[0] / xc[2] + k[0, 2], k[1, 1] * xc[1] / xc[2] + k[1, 2], xc[2]


@pytest.mark.parametrize("blob,frame,segment,offset", [
    ("door", SC.FRAME_DOOR, "approach", (0.0, 0.0, 0.0)),
    ("handle", SC.FRAME_HANDLE, "approach", (0.05, 0.0, 0.0)),   # the hub's centre
    ("wrist", SC.FRAME_WRIST, "turn", (0.0, 0.0, 0.0)),
])
@pytest.mark.parametrize("side", ["left", "right"])
def test_camera_shows_blob_where_geometry_says(full_log, blob, frame, segment, offset, side):
    """PNG frames decode with OpenCV; each blob colour is at the projection of its TF frame."""
    img_topic = SC.TOPIC_CAMERA_LEFT_IMAGE if side == "left" else SC.TOPIC_CAMERA_RIGHT_IMAGE
    info_topic = SC.TOPIC_CAMERA_LEFT_INFO if side == "left" else SC.TOPIC_CAMERA_RIGHT_INFO
    cam_frame = SC.FRAME_CAMERA_LEFT if side == "left" else SC.FRAME_CAMERA_RIGHT
    span = {s[0]: s for s in full_log.segments}[segment]
    lo, hi = span[1], span[2]
    if segment == "approach":     # the handle is only resolvable near the door
        lo = hi - 40 if blob == "handle" else lo
    hits = checked = 0
    for (t, img), (_, info) in zip(full_log.messages[img_topic], full_log.messages[info_topic]):
        step = round(t / 5e7)
        if not lo <= step <= hi:
            continue
        assert img.format == "png" and info.header.frame_id == cam_frame
        bgr = cv2.imdecode(np.frombuffer(bytes(img.data), np.uint8), cv2.IMREAD_COLOR)
        assert bgr.shape == (info.height, info.width, 3) == (120, 160, 3)
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        tf = _tf_at(full_log, t)
        pos, rot = tf[frame]
        u, v, z = _project(info, tf[cam_frame], pos + rot @ np.array(offset))
        if z <= 0 or not (4 <= u < info.width - 4 and 4 <= v < info.height - 4):
            continue
        checked += 1
        mask = _hue_mask(rgb, SC.BLOB_COLOURS_RGB[blob])
        r, c = round(v), round(u)
        # the marker band is seen from behind the forearm, which hides its centre: look nearby
        hits += bool(mask[r - 4:r + 5, c - 4:c + 5].any())
    assert checked >= 5
    assert hits >= 0.9 * checked, f"{blob}: colour at the projection in {hits}/{checked} frames"


def test_blob_hues_used_only_by_their_objects(full_log: DecodedLog):
    room = json.loads(full_log.attachments["model/room.json"].data)
    colours = [tuple(b["rgba"][:3]) for b in room["boxes"]]
    for name in ("model/spangle.urdf", "model/door.urdf"):
        root = ET.fromstring(full_log.attachments[name].data)
        for mat in root.iter("material"):
            col = mat.find("color")
            if col is not None:
                rgba = tuple(float(x) for x in col.get("rgba").split())
                if rgba[:3] not in SC.BLOB_COLOURS_RGB.values():
                    colours.append(rgba[:3])
    for colour in colours:
        _, s, _ = colorsys.rgb_to_hsv(*colour)
        assert s < 0.6, f"{colour} is saturated enough to be confused with a blob colour"


def test_metadata_and_attachments(full_log: DecodedLog):
    meta = full_log.meta
    assert meta["demo_id"] == "demo-000000" and meta["seed"] == "0"
    assert RecordConfig(**json.loads(meta["config"])) == RecordConfig()
    assert meta["version"]
    for name in ("model/spangle.urdf", "model/door.urdf"):
        att = full_log.attachments[name]
        assert att.media_type == C.ATTACHMENT_MEDIA_URDF
        ET.fromstring(att.data)   # well-formed
    for seg in SC.SEGMENTS:
        assert len(full_log.attachments[f"state/{seg}.bullet"].data) > 1000
        state = json.loads(full_log.attachments[f"state/{seg}.json"].data)
        assert state["demonstrator"]["segment"] == SC.SEGMENTS.index(seg)


def test_same_seed_same_bytes_other_seed_differs():
    cfg = RecordConfig(max_duration_s=6.0)
    a, _ = record_bytes(3, cfg)
    b, _ = record_bytes(3, cfg)
    c, _ = record_bytes(4, cfg)
    assert a == b
    assert a != c


def test_log_structure_crcs_and_summary(full_log: DecodedLog):
    """Chunk CRCs check out, the summary's statistics match, the profile is ros2."""
    import io

    from mcap.reader import make_reader

    reader = make_reader(io.BytesIO(full_log.data), validate_crcs=True)
    n = sum(1 for _ in reader.iter_messages())
    summary = make_reader(io.BytesIO(full_log.data)).get_summary()
    assert summary.statistics.message_count == n == sum(map(len, full_log.messages.values()))
    assert make_reader(io.BytesIO(full_log.data)).get_header().profile == "ros2"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert {c.topic for c in summary.channels.values()} == set(SC.TOPIC_TYPES)
    assert {s.name for s in summary.schemas.values()} == set(SC.TOPIC_TYPES.values())


def test_full_demonstration_is_byte_identical(full_log: DecodedLog):
    """The whole default log (cameras, stored simulator states, attachments) repeats exactly."""
    again, _ = record_bytes(0, RecordConfig())
    assert again == full_log.data

"""Write one demonstration through the project's log writer (`sas_pipe.logs.LogWriter`).

`McapSink` turns an Episode's control steps into the Spangle channels' messages (plain dicts
shaped like their ROS 2 types); the LogWriter packs them with the rosbags typestore's CDR
serializers into MCAP as rosbag2 writes it. Log time = the recording's start time (a function of
the seed, `sas_pipe.logs.start_time_ns`) + simulation time; every header stamp is the same time.
Nothing in the file depends on the wall clock, so a seed gives the same bytes every time.
"""

from __future__ import annotations

import json
import math
from collections.abc import Collection
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from sas_pipe import __version__
from sas_pipe import constants as C
from sas_pipe.logs import LogWriter, start_time_ns
from sas_pipe.robot.bullet_state import save_bullet
from sas_pipe.robot.interface import ROBOT_KEY, demo_name
from sas_pipe.robot.log_parts import MEDIA_BULLET, MEDIA_JSON, quaternion, vector3
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.constants import ROBOT_NAME
from sas_pipe.robot.spangle.demonstrator import phase_label
from sas_pipe.robot.spangle.episode import Episode, StepData
from sas_pipe.robot.spangle.robot import ALL_JOINTS
from sas_pipe.robot.spangle.sensors import SONAR_RANGE_MIN_M

CAMERA_BASELINE_M = 0.10   # left/right camera separation (spangle.urdf camera joints)


def encode_png(rgb: np.ndarray) -> bytes:
    """(H, W, 3) RGB uint8 -> PNG bytes (OpenCV writes BGR, so convert first)."""
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                           [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise RuntimeError("OpenCV could not encode a camera frame as PNG")
    return buf.tobytes()


def encode_image(rgb: np.ndarray, fmt: str = "png") -> bytes:
    """(H, W, 3) RGB uint8 -> a CompressedImage's bytes: "png" (what every log holds) or
    "bmp" (uncompressed, lossless like png: the same pixels decode from it, at a small part of
    the cost; evaluate's online messages, which are never written)."""
    if fmt == "png":
        return encode_png(rgb)
    if fmt != "bmp":
        raise ValueError(f"image format {fmt!r}: png or bmp")
    ok, buf = cv2.imencode(".bmp", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("OpenCV could not encode a camera frame as BMP")
    return buf.tobytes()


class McapSink:
    """Receives an Episode's control steps and writes them through `writer`.

    writer: a `LogWriter` (on an open stream), or an object with the mcap Writer's methods,
    which is wrapped in one (evaluate's in-memory capture of a step's messages). Its clock
    starts at `start_time_ns(seed)`. image_format: the camera frames' encoding
    (`encode_image`; a log's is png)."""

    def __init__(self, writer, demo_id: str, seed: int, cfg, image_format: str = "png"):
        self.image_format = image_format
        self.log = writer if isinstance(writer, LogWriter) else LogWriter(writer)
        if not self.log.declared:   # Spangle's channels, in the one order of every log
            self.log.declare(SC.TOPIC_TYPES)
        self.log.start(start_time_ns(seed))
        self.writer, self.demo_id, self.seed, self.cfg = self.log, demo_id, seed, cfg

    def header(self, t: float, frame_id: str = "") -> dict[str, Any]:
        return {"stamp": self.log.stamp(t), "frame_id": frame_id}

    def _write(self, topic: str, msg: dict[str, Any], t: float) -> None:
        self.log.write(topic, msg, t)

    # --- Sink protocol ----------------------------------------------------------------------
    def segment_start(self, ep: Episode, segment: int, step: int) -> None:
        """Store the simulator's full state and the demonstrator's at the segment's start."""
        if not self.cfg.save_segment_states:
            return
        name = SC.SEGMENTS[segment]
        t = step / self.cfg.control_rate_hz
        self.log.attach(f"state/{name}.bullet", MEDIA_BULLET, save_bullet(ep.p), t)
        self.log.attach(f"state/{name}.json", MEDIA_JSON,
                        json.dumps(ep.snapshot(step), sort_keys=True).encode(), t)

    def control_step(self, ep: Episode, d: StepData,
                     topics: Collection[str] | None = None) -> None:
        """Write the step's messages on every channel, or only on `topics` (evaluate's online
        features build the few a policy's programs read: the others' messages, the /tf
        frames' rotations above all, were most of a rollout's step outside the simulator)."""
        t = d.t
        cmd = d.command
        # one stamp for the step's headers, made on the first (every header of a step carries
        # the same time; the messages only read it)
        stamps: list[dict[str, int]] = []

        def header(t: float, frame_id: str = "") -> dict[str, Any]:
            if not stamps:
                stamps.append(self.log.stamp(t))
            return {"stamp": stamps[0], "frame_id": frame_id}

        wanted = (lambda topic: True) if topics is None else topics.__contains__

        if wanted(SC.TOPIC_JOINT_STATES):
            self._write(SC.TOPIC_JOINT_STATES, {
                "header": header(t, SC.FRAME_BASE), "name": list(ALL_JOINTS),
                "position": d.joint_position.tolist(), "velocity": d.joint_velocity.tolist(),
                "effort": d.joint_effort.tolist()}, t)
        if wanted(SC.TOPIC_SONAR):
            self._write(SC.TOPIC_SONAR, {
                "header": header(t, SC.FRAME_BASE), "angle_min": 0.0,
                "angle_max": 2 * math.pi * (SC.SONAR_COUNT - 1) / SC.SONAR_COUNT,
                "angle_increment": 2 * math.pi / SC.SONAR_COUNT, "time_increment": 0.0,
                "scan_time": 1.0 / self.cfg.control_rate_hz, "range_min": SONAR_RANGE_MIN_M,
                "range_max": SC.SONAR_MAX_RANGE_M, "ranges": np.asarray(d.sonar_m, float).tolist(),
                "intensities": []}, t)
        if wanted(SC.TOPIC_CMD_VEL):
            self._write(SC.TOPIC_CMD_VEL, {"linear": vector3((cmd.speed_m_s, 0.0, 0.0)),
                                          "angular": vector3((0.0, 0.0, cmd.turn_rad_s))}, t)
        if wanted(SC.TOPIC_ARM_COMMAND):
            self._write(SC.TOPIC_ARM_COMMAND, {
                "header": header(t, SC.FRAME_BASE), "name": list(SC.ARM_COMMAND_NAMES),
                "position": [float(x) for x in cmd.arm_target_rad] + [float(cmd.gripper_target_m)],
                "velocity": [float(x) for x in cmd.arm_rad_s] + [float(cmd.gripper_m_s)],
                "effort": []}, t)
        c = d.contacts
        if wanted(SC.TOPIC_CONTACTS):
            self._write(SC.TOPIC_CONTACTS, {
                "header": header(t, SC.FRAME_BASE), "gripper_touch": bool(c.gripper_touch),
                "gripper_beam": bool(c.gripper_beam), "name": list(SC.CONTACT_SENSORS),
                "in_contact": [bool(x) for x in c.in_contact],
                "normal_force": [float(x) for x in c.normal_force_n]}, t)
        if wanted(SC.TOPIC_SEGMENT):
            phase, phase_index = phase_label(cmd.segment, cmd.phase)
            self._write(SC.TOPIC_SEGMENT, {"header": header(t), "index": int(cmd.segment),
                                          "name": SC.SEGMENTS[cmd.segment], "phase": phase,
                                          "phase_index": phase_index}, t)
        if wanted(C.TOPIC_TF):
            self._write(C.TOPIC_TF, {"transforms": [
                {"header": header(t, SC.FRAME_WORLD), "child_frame_id": child,
                 "transform": {"translation": vector3(pos), "rotation": quaternion(quat)}}
                for child, pos, quat in tf_frames(ep)]}, t)
        if d.images is not None:
            for side, (img_topic, info_topic, frame) in {
                    "left": (SC.TOPIC_CAMERA_LEFT_IMAGE, SC.TOPIC_CAMERA_LEFT_INFO,
                             SC.FRAME_CAMERA_LEFT),
                    "right": (SC.TOPIC_CAMERA_RIGHT_IMAGE, SC.TOPIC_CAMERA_RIGHT_INFO,
                              SC.FRAME_CAMERA_RIGHT)}.items():
                if wanted(img_topic):
                    self._write(img_topic, {
                        "header": header(t, frame), "format": self.image_format,
                        "data": encode_image(d.images[side], self.image_format)}, t)
                if wanted(info_topic):
                    self._write(info_topic, camera_info(ep, side, header(t, frame)), t)

    # --- end of the log ---------------------------------------------------------------------
    def write_metadata(self, ep: Episode, *, success: bool, failure: str,
                       segments: list[list], steps: int, **extra: str) -> None:
        """The log's metadata record (every sas-pipe log has these fields; featurize, report
        and evaluate read them): `segments` [[name, first step, last step], ...], `steps` the
        control steps logged, `robot` the registry name of the robot that made the log;
        `extra` adds fields (a rollout's abstraction)."""
        self.log.write_metadata({
            "demo_id": self.demo_id, "seed": str(self.seed), "config": self.cfg.to_json(),
            "version": __version__, "success": "true" if success else "false",
            "failure": failure, "segments": json.dumps([list(s) for s in segments]),
            "layout": json.dumps(ep.layout.to_dict(), sort_keys=True),
            "start_pose": json.dumps(list(ep.start)),
            "control_rate_hz": repr(self.cfg.control_rate_hz), "steps": str(steps),
            ROBOT_KEY: ROBOT_NAME, **extra})

    def finish(self, ep: Episode) -> None:
        """Metadata (seed, config, version, success, segments) and the model files."""
        demo = ep.demo
        self.write_metadata(ep, success=demo.success, failure=demo.failure,
                            segments=demo.segment_spans(ep.last_step), steps=ep.step_count)
        self.log.attach("model/spangle.urdf", C.ATTACHMENT_MEDIA_URDF,
                        Path(ep.robot.urdf_path).read_bytes())
        self.log.attach("model/door.urdf", C.ATTACHMENT_MEDIA_URDF, ep.world.door_urdf.encode())
        self.log.attach("model/room.json", MEDIA_JSON,
                        json.dumps(ep.world.room_description(), sort_keys=True,
                                   indent=1).encode())


def tf_frames(ep: Episode) -> list[tuple[str, Any, Any]]:
    """(child frame, position, quaternion xyzw) of every frame published on /tf."""
    robot, world = ep.robot, ep.world
    frames = [(SC.FRAME_BASE, *robot.link_frame("base_link")),
              (SC.FRAME_DOOR, *world.panel_centre_pose()),
              (SC.FRAME_HANDLE, *world.handle_pose()),
              (SC.FRAME_WRIST, *robot.link_frame("wrist_marker_link"))]
    if ep.camera is not None:
        for side, frame in (("left", SC.FRAME_CAMERA_LEFT), ("right", SC.FRAME_CAMERA_RIGHT)):
            pos, rot = ep.camera.optical_pose(side)
            frames.append((frame, pos, Rotation.from_matrix(rot).as_quat()))
    return frames


def camera_info(ep: Episode, side: str, header: dict[str, Any]) -> dict[str, Any]:
    """CameraInfo of the pinhole the camera renders with; the pair is rectified (same
    orientation, offset along the optical x axis), so the right P carries Tx = -f * baseline."""
    ph = ep.camera.pinhole
    k = ph.K
    p = np.zeros((3, 4))
    p[:, :3] = k
    if side == "right":
        p[0, 3] = -k[0, 0] * CAMERA_BASELINE_M
    return {"header": header, "height": ph.height_px, "width": ph.width_px,
            "distortion_model": "plumb_bob", "d": [0.0] * 5,
            "k": [float(x) for x in k.ravel()], "r": [float(x) for x in np.eye(3).ravel()],
            "p": [float(x) for x in p.ravel()], "binning_x": 0, "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0,
                    "do_rectify": False}}


def record_demo(writer, seed: int, cfg, demo_id: str | None = None) -> Episode:
    """Simulate the demonstration of `seed` and write it through `writer` (not finished here:
    the caller owns the writer). Returns the finished Episode (success in .demo.success)."""
    demo_id = demo_id or demo_name(seed)
    ep = Episode(seed, cfg)
    try:
        sink = McapSink(writer, demo_id, seed, cfg)
        ep.run(sink)
        sink.finish(ep)
    finally:
        ep.close()
    return ep


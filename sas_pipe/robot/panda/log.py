"""Write a Panda episode through the project's log writer: standard ROS 2 messages only
(sensor_msgs JointState, CompressedImage, CameraInfo; tf2_msgs TFMessage) and a std_msgs/String
naming the skill in force, all stamped with the simulation time after the seed's start time
(`sas_pipe.logs.start_time_ns`), so a seed gives the same bytes every time."""

from __future__ import annotations

import json
from collections.abc import Collection
from typing import Any

import cv2
import numpy as np

from sas_pipe import __version__
from sas_pipe import constants as C
from sas_pipe.logs import LogWriter, start_time_ns
from sas_pipe.robot.interface import ROBOT_KEY, demo_name
from sas_pipe.robot.log_parts import MEDIA_BULLET, MEDIA_JSON, quaternion, vector3
from sas_pipe.robot.panda import constants as K
from sas_pipe.robot.panda.sim import Episode, StepData


def encode_image(rgb: np.ndarray, fmt: str = "png") -> bytes:
    """(H, W, 3) RGB -> PNG (a log's) or BMP (lossless, cheaper: online features) bytes."""
    if fmt not in ("png", "bmp"):
        raise ValueError(f"image format {fmt!r}: png or bmp")
    ok, buf = cv2.imencode(f".{fmt}", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError(f"OpenCV could not encode a camera frame as {fmt}")
    return buf.tobytes()


class PandaSink:
    """Receives an Episode's control steps and writes them through `writer` (a LogWriter, or an
    object with the mcap Writer's methods, wrapped in one)."""

    def __init__(self, writer: Any, demo_id: str, seed: int, cfg: Any,
                 image_format: str = "png"):
        self.log = writer if isinstance(writer, LogWriter) else LogWriter(writer)
        if not self.log.declared:
            self.log.declare(K.TOPIC_TYPES)
        self.log.start(start_time_ns(seed))
        self.demo_id, self.seed, self.cfg, self.image_format = demo_id, seed, cfg, image_format

    def header(self, t: float, frame_id: str = "") -> dict[str, Any]:
        return {"stamp": self.log.stamp(t), "frame_id": frame_id}

    def skill_start(self, ep: Episode, skill: int, step: int) -> None:
        """The simulator's and the episode's state at a skill's start (state/<skill>.*)."""
        if not self.cfg.save_segment_states:
            return
        name, t = K.SKILLS[skill], step / self.cfg.control_rate_hz
        self.log.attach(f"state/{name}.bullet", MEDIA_BULLET, ep.save_bullet(), t)
        self.log.attach(f"state/{name}.json", MEDIA_JSON,
                        json.dumps(ep.snapshot(step), sort_keys=True).encode(), t)

    def control_step(self, ep: Episode, d: StepData,
                     topics: Collection[str] | None = None) -> None:
        """The step's messages on every channel, or only on `topics`."""
        t, header, cmd = d.t, self.header, d.command

        def wanted(topic: str) -> bool:
            return topics is None or topic in topics

        if wanted(K.TOPIC_SKILL):
            self.log.write(K.TOPIC_SKILL, {"data": K.SKILLS[cmd.skill]}, t)
        if wanted(K.TOPIC_JOINT_STATES):
            self.log.write(K.TOPIC_JOINT_STATES, {
                "header": header(t, K.FRAME_BASE), "name": list(K.ALL_JOINTS),
                "position": d.joint_position.tolist(), "velocity": d.joint_velocity.tolist(),
                "effort": d.joint_effort.tolist()}, t)
        if wanted(K.TOPIC_ARM_COMMAND):
            self.log.write(K.TOPIC_ARM_COMMAND, {
                "header": header(t, K.FRAME_BASE), "name": list(K.DRIVEN_JOINTS),
                "position": [], "velocity": [float(x) for x in cmd.qd], "effort": []}, t)
        if wanted(C.TOPIC_TF):
            self.log.write(C.TOPIC_TF, {"transforms": [
                {"header": header(t, K.FRAME_WORLD), "child_frame_id": child,
                 "transform": {"translation": vector3(pos), "rotation": quaternion(quat)}}
                for child, pos, quat in tf_frames(ep)]}, t)
        if d.image is not None:
            if wanted(K.TOPIC_CAMERA_IMAGE):
                self.log.write(K.TOPIC_CAMERA_IMAGE, {
                    "header": header(t, K.FRAME_CAMERA), "format": self.image_format,
                    "data": encode_image(d.image, self.image_format)}, t)
            if wanted(K.TOPIC_CAMERA_INFO):
                self.log.write(K.TOPIC_CAMERA_INFO, camera_info(ep, header(t, K.FRAME_CAMERA)),
                               t)

    def write_metadata(self, ep: Episode, *, success: bool, failure: str,
                       segments: list[list], steps: int, **extra: str) -> None:
        """The metadata record every sas-pipe log has (featurize, report, evaluate read it)."""
        self.log.write_metadata({
            "demo_id": self.demo_id, "seed": str(self.seed), "config": self.cfg.to_json(),
            "version": __version__, "success": "true" if success else "false",
            "failure": failure, "segments": json.dumps([list(s) for s in segments]),
            "layout": json.dumps(ep.layout.to_dict(), sort_keys=True),
            "control_rate_hz": repr(self.cfg.control_rate_hz), "steps": str(steps),
            ROBOT_KEY: K.ROBOT_NAME, **extra})

    def finish(self, ep: Episode) -> None:
        demo = ep.demo
        self.write_metadata(ep, success=demo.success, failure=demo.failure,
                            segments=demo.skill_spans(ep.last_step), steps=ep.step_count)


def tf_frames(ep: Episode) -> list[tuple[str, Any, Any]]:
    """(child frame, position, quaternion xyzw) of every frame on /tf."""
    base = ep.p.getBasePositionAndOrientation(ep.robot)
    hand_pos, hand_quat = ep.hand_pose()
    puck_pos, puck_quat = ep.puck_pose()
    cam_pos, cam_quat = ep.camera.optical_pose()
    return [(K.FRAME_BASE, base[0], base[1]), (K.FRAME_HAND, hand_pos, hand_quat),
            (K.FRAME_PUCK, puck_pos, puck_quat),
            (K.FRAME_TARGET, (*ep.layout.target_xy, 0.0), (0.0, 0.0, 0.0, 1.0)),
            (K.FRAME_CAMERA, cam_pos, cam_quat)]


def camera_info(ep: Episode, header: dict[str, Any]) -> dict[str, Any]:
    k = ep.camera.K
    p = np.zeros((3, 4))
    p[:, :3] = k
    return {"header": header, "height": ep.camera.height, "width": ep.camera.width,
            "distortion_model": "plumb_bob", "d": [0.0] * 5,
            "k": [float(x) for x in k.ravel()], "r": [float(x) for x in np.eye(3).ravel()],
            "p": [float(x) for x in p.ravel()], "binning_x": 0, "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0,
                    "do_rectify": False}}


def record_demo(writer: Any, seed: int, cfg: Any, demo_id: str | None = None) -> Episode:
    """Simulate the demonstration of `seed` and write it through `writer` (not finished here)."""
    ep = Episode(seed, cfg)
    try:
        sink = PandaSink(writer, demo_id or demo_name(seed), seed, cfg)
        ep.run(sink)
        sink.finish(ep)
    finally:
        ep.close()
    return ep

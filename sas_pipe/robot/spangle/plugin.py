"""Spangle behind the robot interface (sas_pipe/robot/interface.py), registered as `spangle`.

Light to import (the registry imports it with every stage's config): the simulator's modules
(PyBullet's episode, OpenCV's sink) are imported by the methods that run them."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from sas_pipe.errors import InputFileError
from sas_pipe.robot.interface import DemoOutcome, Robot
from sas_pipe.robot.spangle import constants as K
from sas_pipe.robot.spangle.config import SpangleConfig
from sas_pipe.robot.spangle.constants import ROBOT_NAME
from sas_pipe.robot.spangle.topics import DEFAULT_TOPICS

if TYPE_CHECKING:
    from sas_pipe.robot.spangle.actuate import Actuator
    from sas_pipe.robot.spangle.episode import Episode
    from sas_pipe.robot.spangle.goals import GoalTest
    from sas_pipe.robot.spangle.mcap_log import McapSink


class Spangle(Robot):
    """Spangle opening a door: skid-steer base, 3-joint arm, wrist, gripper, sonar ring,
    stereo cameras; six skills from the start to through the doorway."""

    name = ROBOT_NAME
    config_class = SpangleConfig
    skills = K.SEGMENTS
    topics = DEFAULT_TOPICS
    topic_types = K.TOPIC_TYPES
    command_roles = ("cmd_vel", "arm_command")
    camera_topics: ClassVar[Mapping[str, str]] = {
        "left": K.TOPIC_CAMERA_LEFT_IMAGE, "right": K.TOPIC_CAMERA_RIGHT_IMAGE}
    tracked_frames = (K.FRAME_BASE, K.FRAME_WRIST)
    models = ("spangle.urdf", "door.urdf")   # robot.py and world.py load them by name
    library = "abstractions.toml"
    # what report draws and export writes
    task = "open the door and roll through it"
    streams: ClassVar[Mapping[str, str]] = {   # DESIGN.md's channel table
        "segment": K.TOPIC_SEGMENT, "joint_states": K.TOPIC_JOINT_STATES, "sonar": K.TOPIC_SONAR,
        "camera_left": K.TOPIC_CAMERA_LEFT_IMAGE, "camera_right": K.TOPIC_CAMERA_RIGHT_IMAGE,
        "cmd_vel": K.TOPIC_CMD_VEL, "arm_command": K.TOPIC_ARM_COMMAND,
        "contacts": K.TOPIC_CONTACTS, "tf": K.TOPIC_TF}
    camera_frames: ClassVar[Mapping[str, str]] = {
        "left": K.FRAME_CAMERA_LEFT, "right": K.FRAME_CAMERA_RIGHT}
    camera_size_px = (K.CAMERA_WIDTH_PX, K.CAMERA_HEIGHT_PX)
    # the log's models (mcap_log.py attaches them): the base pose is the base's inertial frame
    # (getBasePositionAndOrientation), the door's the panel's (world.panel_centre_pose), the
    # handle and the wrist marker their URDF link frames
    frame_models: ClassVar[Mapping[str, tuple[str, str, bool]]] = {
        K.FRAME_BASE: ("model/spangle.urdf", "base_link", True),
        K.FRAME_DOOR: ("model/door.urdf", "door_panel", True),
        K.FRAME_HANDLE: ("model/door.urdf", "handle", False),
        K.FRAME_WRIST: ("model/spangle.urdf", "wrist_marker_link", False)}
    frame_blobs: ClassVar[Mapping[str, str]] = {
        K.FRAME_DOOR: "door", K.FRAME_HANDLE: "handle", K.FRAME_WRIST: "wrist"}

    @property
    def goal_floors(self) -> Mapping[str, Mapping[str, float]]:
        from sas_pipe.robot.spangle.goals import GOAL_FLOORS

        return GOAL_FLOORS

    def record_demo(self, writer: Any, seed: int, cfg: SpangleConfig,
                    demo_id: str) -> DemoOutcome:
        from sas_pipe.robot.spangle.mcap_log import record_demo

        ep = record_demo(writer, seed, cfg, demo_id)
        return DemoOutcome(ep.demo.success, ep.demo.failure, ep.step_count)

    def restore(self, log_path: Path, seed: int, cfg: SpangleConfig, layout: Mapping[str, Any],
                skill: str, bullet: bytes, snapshot: Mapping[str, Any]) -> Episode:
        from sas_pipe.robot.spangle.episode import Episode

        ep = Episode(seed, cfg, rays_skip_robot=True)
        try:
            if ep.layout.to_dict() != layout:
                raise InputFileError(log_path, f"seed {seed} builds a different world than the "
                                     "log records (recorder version changed?): record it again")
            try:
                ep.restore(bullet, dict(snapshot), controller=False)
            except InputFileError:
                raise
            except Exception as exc:  # noqa: BLE001  (pybullet.error, a snapshot of other fields)
                raise InputFileError(log_path, f"the saved start state of {skill!r} does not "
                                     f"restore ({type(exc).__name__}: {exc}); record it "
                                     "again") from None
            if ep.demo.segment != self.skill_index(skill):
                raise InputFileError(log_path, f"the saved state/{skill}.json is of segment "
                                     f"{self.skills[ep.demo.segment]!r}")
        except BaseException:
            ep.close()
            raise
        return ep

    @property
    def phases(self) -> tuple[str, ...]:
        from sas_pipe.robot.spangle.demonstrator import PHASES

        return PHASES

    def goal(self, skill: str) -> GoalTest:
        """A segment's goal test; a phase's ("segment.phase"): where the demonstrator ends it."""
        from sas_pipe.robot.spangle.goals import GoalTest, phase_goal

        return phase_goal(skill) if "." in skill else GoalTest(skill)

    def goal_state(self, skill: str, ep: Episode) -> tuple[dict[str, float], bool]:
        from sas_pipe.robot.spangle.goals import goal_state

        return goal_state(skill, ep)

    def actuator(self, motor: str, action_columns: Sequence[str] | None,
                 held: Mapping[str, float]) -> Actuator:
        from sas_pipe.robot.spangle.actuate import Actuator

        return Actuator(motor, action_columns, held.get("gripper_setpoint_m", 0.0))

    def held_commands(self, commands: Mapping[str, Sequence[Any]], first_step: int
                      ) -> dict[str, float]:
        """The gripper set-point in force at the skill's start (the last arm command before
        it; 0, shut, before any)."""
        arm = commands[K.TOPIC_ARM_COMMAND]
        for step in range(first_step - 1, -1, -1):
            msg = arm[step]
            if msg is not None:
                return {"gripper_setpoint_m": float(msg.position[-1])}
        return {"gripper_setpoint_m": 0.0}

    def sink(self, writer: Any, demo_id: str, seed: int, cfg: SpangleConfig,
             image_format: str = "png") -> McapSink:
        from sas_pipe.robot.spangle.mcap_log import McapSink

        return McapSink(writer, demo_id, seed, cfg, image_format=image_format)

    def replay_command(self, ep: Episode, commands: Mapping[str, Any]) -> None:
        import numpy as np

        vel, arm = commands[K.TOPIC_CMD_VEL], commands[K.TOPIC_ARM_COMMAND]
        ep.robot.command_base(vel.linear.x, vel.angular.z)
        ep.robot.command_arm(np.asarray(arm.velocity[:4]), float(arm.velocity[4]))

    def save_state(self, ep: Episode, step: int) -> tuple[bytes, dict]:
        from sas_pipe.robot.spangle.controller import save_state

        return save_state(ep, step)

    def restore_state(self, seed: int, cfg: SpangleConfig, bullet: bytes,
                      snapshot: Mapping[str, Any]) -> Episode:
        from sas_pipe.robot.spangle.controller import restore_state

        return restore_state(seed, cfg, bullet, dict(snapshot))

    def controller_reaches(self, ep: Episode, skill: str, step: int) -> tuple[bool, int]:
        """The demonstrator's controller of `skill` (spangle/controller.py)."""
        from sas_pipe.robot.spangle.controller import controller_reaches

        return controller_reaches(ep, skill, step)

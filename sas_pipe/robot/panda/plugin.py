"""The Panda behind the robot interface (sas_pipe/robot/interface.py), registered as `panda`.

Light to import (the registry imports it with every stage's config): PyBullet's episode and
OpenCV's sink are imported by the methods that run them."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from sas_pipe.errors import InputFileError
from sas_pipe.programs.program import (
    ROLE_ARM_COMMAND,
    ROLE_CAMERA,
    ROLE_JOINT_STATES,
    ROLE_SEGMENT,
)
from sas_pipe.robot.interface import DemoOutcome, Robot
from sas_pipe.robot.panda import constants as K
from sas_pipe.robot.panda.config import PandaConfig

if TYPE_CHECKING:
    from sas_pipe.robot.panda.actuate import Actuator
    from sas_pipe.robot.panda.goals import GoalTest
    from sas_pipe.robot.panda.log import PandaSink
    from sas_pipe.robot.panda.sim import Episode

LIBRARY_FILE = "panda_abstractions.toml"   # data/: its programs' parameters and abstractions


class Panda(Robot):
    """The Franka Panda pushing a puck to a marked target: reach, push, retreat."""

    name = K.ROBOT_NAME
    config_class = PandaConfig
    skills = K.SKILLS
    topics: ClassVar[Mapping[str, str]] = {
        ROLE_SEGMENT: K.TOPIC_SKILL, ROLE_JOINT_STATES: K.TOPIC_JOINT_STATES,
        ROLE_CAMERA: K.TOPIC_CAMERA_IMAGE, ROLE_ARM_COMMAND: K.TOPIC_ARM_COMMAND}
    topic_types = K.TOPIC_TYPES
    command_roles = (ROLE_ARM_COMMAND,)
    camera_topics: ClassVar[Mapping[str, str]] = {"overhead": K.TOPIC_CAMERA_IMAGE}
    tracked_frames = (K.FRAME_BASE, K.FRAME_HAND)
    models = ()   # the arm's URDF and meshes are pybullet_data's; the rest is built in code
    library = LIBRARY_FILE
    # what report draws and export writes (streams: the default, its roles' topics and /tf)
    task = "push the puck to the target"
    camera_frames: ClassVar[Mapping[str, str]] = {"overhead": K.FRAME_CAMERA}
    camera_size_px = (K.CAMERA_WIDTH_PX, K.CAMERA_HEIGHT_PX)
    frame_blobs: ClassVar[Mapping[str, str]] = {
        K.FRAME_HAND: "hand", K.FRAME_PUCK: "puck", K.FRAME_TARGET: "target"}

    def record_demo(self, writer: Any, seed: int, cfg: PandaConfig,
                    demo_id: str) -> DemoOutcome:
        from sas_pipe.robot.panda.log import record_demo

        ep = record_demo(writer, seed, cfg, demo_id)
        return DemoOutcome(ep.demo.success, ep.demo.failure, ep.step_count)

    def restore(self, log_path: Path, seed: int, cfg: PandaConfig, layout: Mapping[str, Any],
                skill: str, bullet: bytes, snapshot: Mapping[str, Any]) -> Episode:
        from sas_pipe.robot.panda.sim import Episode

        ep = Episode(seed, cfg)
        try:
            if ep.layout.to_dict() != dict(layout):
                raise InputFileError(log_path, f"seed {seed} builds a different world than the "
                                     "log records (recorder version changed?): record it again")
            try:
                ep.restore(bullet, dict(snapshot), controller=False)
            except Exception as exc:  # noqa: BLE001  (pybullet.error, a snapshot of other fields)
                raise InputFileError(log_path, f"the saved start state of {skill!r} does not "
                                     f"restore ({type(exc).__name__}: {exc}); record it "
                                     "again") from None
            if ep.skill != self.skill_index(skill):
                raise InputFileError(log_path, f"the saved state/{skill}.json is of skill "
                                     f"{self.skills[ep.skill]!r}")
        except BaseException:
            ep.close()
            raise
        return ep

    def goal(self, skill: str) -> GoalTest:
        from sas_pipe.robot.panda.goals import GoalTest

        return GoalTest(skill)

    def actuator(self, motor: str, action_columns: Sequence[str] | None,
                 held: Mapping[str, float]) -> Actuator:
        from sas_pipe.robot.panda.actuate import Actuator

        return Actuator(motor, action_columns, self.parameters())

    def held_commands(self, commands: Mapping[str, Sequence[Any]], first_step: int
                      ) -> dict[str, float]:
        """Nothing: the fingers stay shut and the joints not driven hold the home pose."""
        return {}

    def sink(self, writer: Any, demo_id: str, seed: int, cfg: PandaConfig,
             image_format: str = "png") -> PandaSink:
        from sas_pipe.robot.panda.log import PandaSink

        return PandaSink(writer, demo_id, seed, cfg, image_format=image_format)

    def replay_command(self, ep: Episode, commands: Mapping[str, Any]) -> None:
        import numpy as np

        ep.command_joints(np.asarray(commands[K.TOPIC_ARM_COMMAND].velocity, float))

    def save_state(self, ep: Episode, step: int) -> tuple[bytes, dict]:
        return ep.save_bullet(), ep.snapshot(step)

    def restore_state(self, seed: int, cfg: PandaConfig, bullet: bytes,
                      snapshot: Mapping[str, Any]) -> Episode:
        from sas_pipe.robot.panda.sim import Episode

        ep = Episode(seed, cfg)
        try:
            ep.restore(bullet, dict(snapshot))
        except BaseException:
            ep.close()
            raise
        return ep

    def controller_reaches(self, ep: Episode, skill: str, step: int) -> tuple[bool, int]:
        """The demonstrator's controller of `skill` from `ep`'s state, until its goal holds or
        max_duration_s runs out (no command noise)."""
        import math

        goal, index = self.goal(skill), self.skill_index(skill)
        ep.demo.skill, ep.demo.phase = index, 0
        budget = math.ceil(ep.cfg.max_duration_s * ep.cfg.control_rate_hz)
        for i in range(budget):
            if goal.reached(ep):
                return True, i
            ep.command_joints(ep.demo.step(step + i).qd)
            ep.advance()
        return goal.reached(ep), budget


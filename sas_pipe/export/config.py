"""export's configuration: the format, the step clock, which topic is which stream, the task."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from sas_pipe import constants as C
from sas_pipe.errors import ConfigError
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.settings import StageSettings, setting

FORMATS = ("lerobot",)
CLOCK_AUTO = "auto"
CLOCKS = (CLOCK_AUTO, "segment", "joint_states")

# The streams a dataset's frames carry, and Spangle's topic for each (DESIGN.md's channel
# table). joint_states is required; a log without one of the others leaves its feature out.
STREAMS: dict[str, str] = {
    "segment": SC.TOPIC_SEGMENT,
    "joint_states": SC.TOPIC_JOINT_STATES,
    "sonar": SC.TOPIC_SONAR,
    "camera_left": SC.TOPIC_CAMERA_LEFT_IMAGE,
    "camera_right": SC.TOPIC_CAMERA_RIGHT_IMAGE,
    "cmd_vel": SC.TOPIC_CMD_VEL,
    "arm_command": SC.TOPIC_ARM_COMMAND,
    "contacts": SC.TOPIC_CONTACTS,
    "tf": C.TOPIC_TF,
}


@dataclass(frozen=True)
class ExportConfig(StageSettings):
    """Settings of the export stage (each field's help is its metadata)."""

    SECTION = "export"

    format: str = setting("lerobot", "The output format: lerobot (LeRobot's dataset v3.0 "
                          "layout).", choices=FORMATS)
    clock: str = setting(
        CLOCK_AUTO, "The stream whose messages are the frames (one frame per control step, "
        "featurize's clock): auto is the segment topic where the log has it, else the joint "
        "states.", choices=CLOCKS)
    topics: Mapping[str, str] = setting(
        default_factory=dict, help="Stream -> topic (streams: segment, joint_states, sonar, "
        "camera_left, camera_right, cmd_vel, arm_command, contacts, tf); missing streams take "
        "Spangle's topics.", option="--topic")
    task: str = setting(
        "open the door and roll through it", "The task text of every frame (LeRobot's "
        "meta/tasks.parquet; the skills are the per-frame segment column).")
    robot_type: str = setting("spangle", "info.json's robot_type.")
    data_file_size_mb: float = setting(
        100.0, "A data file is closed and the next begun once it holds this many MB "
        "(LeRobot's data_files_size_in_mb).")
    video: bool = setting(
        False, "Camera frames as video (videos/<camera>/chunk-*/file-*.mp4, FFV1: lossless) "
        "instead of PNG image features in the data files; needs frames at a fixed rate.")
    overwrite: bool = setting(False, "Replace OUT if it exists (else an existing OUT is an "
                              "error).")

    def __post_init__(self) -> None:
        unknown = set(self.topics) - set(STREAMS)
        if unknown:
            raise ConfigError("export.topics", sorted(unknown),
                              f"streams among {', '.join(STREAMS)}")
        for stream, topic in self.topics.items():
            if not isinstance(topic, str) or not topic.startswith("/"):
                raise ConfigError(f"export.topics.{stream}", topic,
                                  f"a topic name such as {STREAMS[stream]!r}")
        object.__setattr__(self, "topics", {**STREAMS, **self.topics})
        if not self.task.strip():
            raise ConfigError("export.task", self.task, "a non-empty task text")
        if not self.data_file_size_mb > 0:
            raise ConfigError("export.data_file_size_mb", self.data_file_size_mb,
                              "a size in MB above 0")

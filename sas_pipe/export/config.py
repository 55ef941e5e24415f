"""export's configuration: the format, the step clock, which topic is which stream, the task."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

from sas_pipe.errors import ConfigError
from sas_pipe.robot.interface import Robot
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS
from sas_pipe.settings import StageSettings, setting

FORMATS = ("lerobot",)
CLOCK_AUTO = "auto"
CLOCKS = (CLOCK_AUTO, "segment", "joint_states")

# The streams a dataset's frames can carry and the message types each takes (the first is the
# one the error names): a camera is a stream `camera_<name>` of CompressedImage (its frames are
# observation.images.<name>); the segment stream is a sas_pipe_msgs/Segment or a std_msgs/String
# naming the skill. joint_states is required; a log without one of the others leaves its
# feature out.
CAMERA_PREFIX = "camera_"
CAMERA_TYPE = "sensor_msgs/msg/CompressedImage"
STREAM_TYPES: dict[str, tuple[str, ...]] = {
    "segment": ("sas_pipe_msgs/msg/Segment", "std_msgs/msg/String"),
    "joint_states": ("sensor_msgs/msg/JointState",),
    "sonar": ("sensor_msgs/msg/LaserScan",),
    "cmd_vel": ("geometry_msgs/msg/Twist",),
    "arm_command": ("sensor_msgs/msg/JointState",),
    "contacts": ("sas_pipe_msgs/msg/Contacts",),
    "tf": ("tf2_msgs/msg/TFMessage",),
}
# The default robot's topic of each stream (its `streams`: Spangle's are DESIGN.md's channel
# table), its task and its name: a run of another robot takes its own (`for_robot`).
STREAMS: dict[str, str] = dict(ROBOTS[DEFAULT_ROBOT].streams)
DEFAULT_TASK = ROBOTS[DEFAULT_ROBOT].task
DEFAULT_ROBOT_TYPE = DEFAULT_ROBOT


def stream_types(stream: str) -> tuple[str, ...]:
    """The message types `stream` takes (none: not a stream export knows)."""
    if stream.startswith(CAMERA_PREFIX) and len(stream) > len(CAMERA_PREFIX):
        return (CAMERA_TYPE,)
    return STREAM_TYPES.get(stream, ())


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
        "camera_<name>, cmd_vel, arm_command, contacts, tf); missing streams take the run's "
        "robot's topics (its record manifest's; the default robot's for logs from "
        "elsewhere).", option="--topic")
    task: str = setting(
        DEFAULT_TASK, "The task text of every frame (LeRobot's meta/tasks.parquet; the skills "
        "are the per-frame segment column); default: the run's robot's task.")
    robot_type: str = setting(DEFAULT_ROBOT_TYPE, "info.json's robot_type (default: the run's "
                              "robot's name).")
    data_file_size_mb: float = setting(
        100.0, "A data file is closed and the next begun once it holds this many MB "
        "(LeRobot's data_files_size_in_mb).")
    video: bool = setting(
        False, "Camera frames as video (videos/<camera>/chunk-*/file-*.mp4, FFV1: lossless) "
        "instead of PNG image features in the data files; needs frames at a fixed rate.")
    overwrite: bool = setting(False, "Replace OUT if it exists (else an existing OUT is an "
                              "error).")

    def __post_init__(self) -> None:
        unknown = {s for s in self.topics if not stream_types(s)}
        if unknown:
            raise ConfigError("export.topics", sorted(unknown),
                              f"streams among {', '.join(STREAMS)} (a camera: camera_<name>)")
        for stream, topic in self.topics.items():
            if not isinstance(topic, str) or not topic.startswith("/"):
                raise ConfigError(f"export.topics.{stream}", topic,
                                  f"a topic name such as {STREAMS.get(stream, '/ns/topic')!r}")
        object.__setattr__(self, "topics", {**STREAMS, **self.topics})
        if not self.task.strip():
            raise ConfigError("export.task", self.task, "a non-empty task text")
        if not self.data_file_size_mb > 0:
            raise ConfigError("export.data_file_size_mb", self.data_file_size_mb,
                              "a size in MB above 0")

    def for_robot(self, robot: Robot) -> ExportConfig:
        """This config for a run of `robot`: the streams, task and robot_type still at the
        default robot's take `robot`'s (its `streams`, `task`, `name`), and a stream given
        another topic keeps it. The default robot's runs keep the config as it is."""
        if robot.name == DEFAULT_ROBOT:
            return self
        given = {s: t for s, t in self.topics.items() if t != STREAMS.get(s)}
        out = dataclasses.replace(
            self, task=(robot.task or self.task) if self.task == DEFAULT_TASK else self.task,
            robot_type=robot.name if self.robot_type == DEFAULT_ROBOT_TYPE else self.robot_type)
        object.__setattr__(out, "topics", {**robot.streams, **given})
        return out

"""ReportConfig: every setting of the report stage, checked when built."""

from __future__ import annotations

from dataclasses import dataclass

from sas_pipe.errors import ConfigError
from sas_pipe.model.config import SELECT_SEGMENT_SOURCES
from sas_pipe.robot.registry import ROBOTS
from sas_pipe.settings import StageSettings, setting

# every registered robot's camera names (the default robot's first): blob_camera's choices
CAMERA_NAMES: tuple[str, ...] = tuple(dict.fromkeys(
    name for robot in ROBOTS for name in ROBOTS[robot].camera_topics))


@dataclass(frozen=True)
class ReportConfig(StageSettings):
    """Settings of `report` (each field's help is its metadata)."""

    SECTION = "report"

    demo_id: str | None = setting(
        None, "Demonstration to show on the timeline (default: the first with a log and "
        "features).", option="--demo", aliases=("--demo-id",))
    spawn: bool = setting(
        False, "Open the Rerun viewer on the recording when done (where there is a display).")
    blob_camera: str | None = setting(
        None, "The camera featurize's blob program read, one of the log's robot's cameras "
        "(default: the one the feature table's metadata names, else its first: Spangle's "
        "left). The table's blobs are drawn on it; the other cameras get the blob detector "
        "run on their own images.", choices=CAMERA_NAMES)
    figures: bool = setting(True, "Also write the PNG figures.")
    logs: tuple[str, ...] = setting(
        (), "More logs, besides RUN_DIR/logs/, as featurize's --logs takes them (.mcap "
        "files, rosbag2 directories, folders of them); the shown demonstration's log is found "
        "among them by id.", multiple=True)
    segments: str = setting(
        "recorded", "The segments the selection was made on: recorded; auto (the detected "
        "skills of `select --segments auto`: the trends and policies are then the skills', and "
        "the detected boundaries are drawn against the recorded ones on the timeline and in "
        "figures/segments.png); or phases (the phase level of `select --segments phases`: the "
        "trends, policies and timeline are its skills').", choices=SELECT_SEGMENT_SOURCES)

    def __post_init__(self) -> None:
        if self.blob_camera is not None and self.blob_camera not in CAMERA_NAMES:
            raise ConfigError("blob_camera", self.blob_camera, f"one of {', '.join(CAMERA_NAMES)}")
        if self.demo_id is not None and (not self.demo_id or "/" in self.demo_id):
            raise ConfigError("demo_id", self.demo_id, "a demonstration id (a log's file stem)")
        if self.segments not in SELECT_SEGMENT_SOURCES:
            raise ConfigError("segments", self.segments,
                              f"one of {', '.join(SELECT_SEGMENT_SOURCES)}")

"""The report stage's settings."""

from __future__ import annotations

from dataclasses import dataclass

from sas_pipe.errors import ConfigError
from sas_pipe.report.demo_log import CAMERA_SIDES
from sas_pipe.select.config import SEGMENT_SOURCES


@dataclass(frozen=True)
class ReportConfig:
    """demo_id: the demonstration shown on the timeline (None: the first with a log and features).
    spawn: open the Rerun viewer on the recording when done (needs a display).
    blob_camera: the camera the blob program read; None: the one the feature table's metadata
    names (featurize records its topics), else "left" (featurize's default). The table's blobs
    are drawn on it; the other camera gets the blob program's detector run on its own images.
    figures: also write the PNG figures.
    logs: more logs besides RUN/logs/, as featurize's --logs takes them (.mcap files, rosbag2
    directories, folders of them); the shown demonstration's log is found among them by id.
    segments: "recorded" (the selection was made on the recorded segments) or "auto" (on the
    detected skills, `select --segments auto`): the trends and policies are then the skills',
    and the detected boundaries are drawn against the recorded ones on the timeline and in
    figures/segments.png.
    """

    demo_id: str | None = None
    spawn: bool = False
    blob_camera: str | None = None
    figures: bool = True
    logs: tuple[str, ...] = ()
    segments: str = "recorded"

    def __post_init__(self) -> None:
        if self.blob_camera is not None and self.blob_camera not in CAMERA_SIDES:
            raise ConfigError("blob_camera", self.blob_camera, f"one of {', '.join(CAMERA_SIDES)}")
        if self.demo_id is not None and (not self.demo_id or "/" in self.demo_id):
            raise ConfigError("demo_id", self.demo_id, "a demonstration id (a log's file stem)")
        if self.segments not in SEGMENT_SOURCES:
            raise ConfigError("segments", self.segments, f"one of {', '.join(SEGMENT_SOURCES)}")

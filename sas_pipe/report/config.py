"""The report stage's settings."""

from __future__ import annotations

from dataclasses import dataclass

from sas_pipe.errors import ConfigError
from sas_pipe.report.demo_log import CAMERA_SIDES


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
    """

    demo_id: str | None = None
    spawn: bool = False
    blob_camera: str | None = None
    figures: bool = True
    logs: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.blob_camera is not None and self.blob_camera not in CAMERA_SIDES:
            raise ConfigError("blob_camera", self.blob_camera, f"one of {', '.join(CAMERA_SIDES)}")
        if self.demo_id is not None and (not self.demo_id or "/" in self.demo_id):
            raise ConfigError("demo_id", self.demo_id, "a demonstration id (a log's file stem)")

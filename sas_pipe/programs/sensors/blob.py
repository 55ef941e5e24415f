"""Sensor program `blob`, bindings door, handle, wrist: the colour blob in the camera image.

Camera: the left camera by default (the `camera` role; the config can point it at the right
one). One camera, not both: the paper's blob features are 2-D positions in one image, and
mixing the two views would mix their disparities into x. The camera runs at half the control
rate; each step uses the latest frame at or before it (the program keeps the last message).
"""

from __future__ import annotations

from typing import Any

from sas_pipe.constants import BLOB_COLOURS_RGB
from sas_pipe.programs.blob_detect import FRAME_BLOBS, Blob, ImageDecodeError
from sas_pipe.programs.program import (
    ROLE_CAMERA,
    Program,
    ProgramInputError,
    Range,
)
from sas_pipe.programs.registry import SENSORS

BLOB_FEATURES = ("h", "w", "x", "y")


def blob_of(program: Program, msg: Any, colour: str) -> Blob | None:
    try:
        return FRAME_BLOBS.get(msg, colour)
    except ImageDecodeError as exc:
        raise ProgramInputError(program.label, ROLE_CAMERA,
                                f"{exc} (format {getattr(msg, 'format', '?')!r})") from None


@SENSORS.register
class BlobSensor(Program):
    """s.blob.<binding>.{h,w,x,y}, image-normalised [0, 1]; null while the blob is not visible."""

    name = "blob"
    kind = "sensor"
    roles = (ROLE_CAMERA,)
    bindings = tuple(BLOB_COLOURS_RGB)

    def _ranges(self) -> dict[str, Range]:
        return {f: (0.0, 1.0) for f in BLOB_FEATURES}

    def reset(self) -> None:
        self._blob: Blob | None = None

    def update(self, role: str, msg: Any) -> None:
        if role == ROLE_CAMERA:
            self._blob = blob_of(self, msg, self.binding)

    def feature_values(self) -> list[float | None]:
        b = self._blob
        return [None] * 4 if b is None else [b.h, b.w, b.x, b.y]  # BLOB_FEATURES' order

"""Sensor program `blob`, one binding per colour of its `colours_rgb` parameter (Spangle's:
door, handle, wrist): the colour blob in the camera image.

Camera: the left camera by default (the `camera` role; the config can point it at the right
one). One camera, not both: the paper's blob features are 2-D positions in one image, and
mixing the two views would mix their disparities into x. The camera runs at half the control
rate; each step uses the latest frame at or before it (the program keeps the last message).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sas_pipe.programs.blob_detect import FRAME_BLOBS, Blob, ImageDecodeError, hue_of
from sas_pipe.programs.params import ProgramParameterError
from sas_pipe.programs.program import (
    ROLE_CAMERA,
    Program,
    ProgramInputError,
    Range,
)
from sas_pipe.programs.registry import SENSORS

BLOB_FEATURES = ("h", "w", "x", "y")


def colour_hues(kind: str, program: str, value: Any) -> dict[str, int]:
    """The `colours_rgb` parameter (name -> [r, g, b] in [0, 1]) as name -> OpenCV hue."""
    ok = isinstance(value, Mapping) and value and all(
        isinstance(rgb, list) and len(rgb) == 3
        and all(isinstance(c, (int, float)) and not isinstance(c, bool) and 0 <= c <= 1
                for c in rgb) for rgb in value.values())
    if not ok:
        raise ProgramParameterError(kind, program, "colours_rgb", "must map each blob name to "
                                    "[r, g, b] in [0, 1]")
    return {name: hue_of(tuple(rgb)) for name, rgb in value.items()}


def blob_of(program: Program, msg: Any, hue: int) -> Blob | None:
    try:
        return FRAME_BLOBS.get(msg, hue)
    except ImageDecodeError as exc:
        raise ProgramInputError(program.label, ROLE_CAMERA,
                                f"{exc} (format {getattr(msg, 'format', '?')!r})") from None


@SENSORS.register
class BlobSensor(Program):
    """s.blob.<binding>.{h,w,x,y}, image-normalised [0, 1]; null while the blob is not visible."""

    name = "blob"
    kind = "sensor"
    roles = (ROLE_CAMERA,)

    @classmethod
    def binding_names(cls, params: Mapping[str, Any]) -> tuple[str, ...]:
        return tuple(params.get("colours_rgb") or ())

    def configure(self) -> None:
        self.hues = colour_hues(self.kind, self.name, self.param("colours_rgb"))

    def _ranges(self) -> dict[str, Range]:
        return {f: (0.0, 1.0) for f in BLOB_FEATURES}

    def reset(self) -> None:
        self._blob: Blob | None = None

    def update(self, role: str, msg: Any) -> None:
        if role == ROLE_CAMERA:
            self._blob = blob_of(self, msg, self.hues[self.binding])

    def feature_values(self) -> list[float | None]:
        b = self._blob
        return [None] * 4 if b is None else [b.h, b.w, b.x, b.y]  # BLOB_FEATURES' order

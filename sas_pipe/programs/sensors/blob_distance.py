"""Sensor program `blob_distance`, pairs door_handle and handle_wrist: blob a, and b relative to a.

Columns h, w, x, y are blob a's; dh, dw, dx, dy are b's minus a's. While a is not visible every
column is null; while only b is missing, h..y hold a and the deltas are null.
"""

from __future__ import annotations

from typing import Any

from sas_pipe.programs.blob_detect import Blob
from sas_pipe.programs.program import ROLE_CAMERA, Program, Range
from sas_pipe.programs.registry import SENSORS
from sas_pipe.programs.sensors.blob import BLOB_FEATURES, blob_of

PAIRS: dict[str, tuple[str, str]] = {"door_handle": ("door", "handle"),
                                     "handle_wrist": ("handle", "wrist")}


@SENSORS.register
class BlobDistanceSensor(Program):
    """s.blob_distance.<a>_<b>.{h,w,x,y} in [0, 1] and .{dh,dw,dx,dy} in [-1, 1]."""

    name = "blob_distance"
    kind = "sensor"
    roles = (ROLE_CAMERA,)
    bindings = tuple(PAIRS)

    def _ranges(self) -> dict[str, Range]:
        out = {f: (0.0, 1.0) for f in BLOB_FEATURES}
        out.update({f"d{f}": (-1.0, 1.0) for f in BLOB_FEATURES})
        return out

    def reset(self) -> None:
        self._a: Blob | None = None
        self._b: Blob | None = None

    def update(self, role: str, msg: Any) -> None:
        if role == ROLE_CAMERA:
            a, b = PAIRS[self.binding]
            self._a, self._b = blob_of(self, msg, a), blob_of(self, msg, b)

    def feature_values(self) -> list[float | None]:
        a, b = self._a, self._b  # columns: a's h, w, x, y, then b - a of each
        if a is None:
            return [None] * 8
        if b is None:
            return [a.h, a.w, a.x, a.y, None, None, None, None]
        return [a.h, a.w, a.x, a.y, b.h - a.h, b.w - a.w, b.x - a.x, b.y - a.y]

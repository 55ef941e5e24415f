"""Sensor program `blob_distance`, one binding per pair of its `pairs` parameter (Spangle's:
door_handle, handle_wrist; the colours are the blob program's): blob a, and b relative to a.

Columns h, w, x, y are blob a's; dh, dw, dx, dy are b's minus a's. While a is not visible every
column is null; while only b is missing, h..y hold a and the deltas are null.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sas_pipe.programs.blob_detect import Blob
from sas_pipe.programs.params import ProgramParameterError
from sas_pipe.programs.program import ROLE_CAMERA, Program, Range
from sas_pipe.programs.registry import SENSORS
from sas_pipe.programs.sensors.blob import BLOB_FEATURES, blob_of, colour_hues


@SENSORS.register
class BlobDistanceSensor(Program):
    """s.blob_distance.<a>_<b>.{h,w,x,y} in [0, 1] and .{dh,dw,dx,dy} in [-1, 1]."""

    name = "blob_distance"
    kind = "sensor"
    roles = (ROLE_CAMERA,)
    inherits = "blob"   # its colours_rgb

    @classmethod
    def binding_names(cls, params: Mapping[str, Any]) -> tuple[str, ...]:
        return tuple(params.get("pairs") or ())

    def configure(self) -> None:
        hues = colour_hues(self.kind, self.name, self.param("colours_rgb"))
        pairs = self.param("pairs")
        if not isinstance(pairs, Mapping) or not all(
                isinstance(p, list) and len(p) == 2 and all(b in hues for b in p)
                for p in pairs.values()):
            raise ProgramParameterError(self.kind, self.name, "pairs", "must map each binding "
                                        f"to two blob names among {', '.join(hues)}")
        self.pair_hues = {k: (hues[a], hues[b]) for k, (a, b) in pairs.items()}

    def _ranges(self) -> dict[str, Range]:
        out = {f: (0.0, 1.0) for f in BLOB_FEATURES}
        out.update({f"d{f}": (-1.0, 1.0) for f in BLOB_FEATURES})
        return out

    def reset(self) -> None:
        self._a: Blob | None = None
        self._b: Blob | None = None

    def update(self, role: str, msg: Any) -> None:
        if role == ROLE_CAMERA:
            a, b = self.pair_hues[self.binding]
            self._a, self._b = blob_of(self, msg, a), blob_of(self, msg, b)

    def feature_values(self) -> list[float | None]:
        a, b = self._a, self._b  # columns: a's h, w, x, y, then b - a of each
        if a is None:
            return [None] * 8
        if b is None:
            return [a.h, a.w, a.x, a.y, None, None, None, None]
        return [a.h, a.w, a.x, a.y, b.h - a.h, b.w - a.w, b.x - a.x, b.y - a.y]

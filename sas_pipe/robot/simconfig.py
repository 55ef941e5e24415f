"""What every simulated robot's recording config shares: bounded settings checked when built,
the physics and camera rates as whole multiples of the control rate, and the log metadata's
config text. A robot's config (Spangle's `SpangleConfig`, the Panda's `PandaConfig`) is a
frozen dataclass of `bounded` settings over `SimConfig`."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import fields
from typing import Any

from sas_pipe.errors import ConfigError
from sas_pipe.settings import StageSettings, setting


def bounded(default: Any, help: str, lo: float | None = None, hi: float | None = None) -> Any:
    """A setting (sas_pipe.settings) with the bounds SimConfig's __post_init__ checks."""
    return setting(default, help[:1].upper() + help[1:] + "."
                   + (f" In [{lo:g}, {hi:g}]." if lo is not None else ""), lo=lo, hi=hi)


class SimConfig(StageSettings):
    """The checks and derived rates of a recording config; its subclass declares the fields
    (`control_rate_hz`, `physics_rate_hz` and `camera_rate_hz` among them)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ("bool", bool):
                if not isinstance(value, bool):
                    raise ConfigError(f.name, value, "true or false")
                continue
            want_int = f.type in ("int", int)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                    want_int and not isinstance(value, int)):
                raise ConfigError(f.name, value, "a whole number" if want_int else "a number")
            lo, hi = f.metadata["lo"], f.metadata["hi"]
            if not (lo <= value <= hi):
                raise ConfigError(f.name, value, f"a value in [{lo}, {hi}]")
        if abs(self.substeps * self.control_rate_hz - self.physics_rate_hz) > 1e-9:
            raise ConfigError("physics_rate_hz", self.physics_rate_hz,
                              f"a whole multiple of control_rate_hz={self.control_rate_hz}")
        if abs(self.camera_every * self.camera_rate_hz - self.control_rate_hz) > 1e-9:
            raise ConfigError("camera_rate_hz", self.camera_rate_hz,
                              f"control_rate_hz={self.control_rate_hz} divided by a whole number")

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return max(1, round(self.physics_rate_hz / self.control_rate_hz))

    @property
    def camera_every(self) -> int:
        """Cameras render on control steps 0, camera_every, 2 * camera_every, ..."""
        return max(1, round(self.control_rate_hz / self.camera_rate_hz))

    def to_json(self) -> str:
        """The log metadata's config text (sorted keys: logs compare it byte for byte)."""
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

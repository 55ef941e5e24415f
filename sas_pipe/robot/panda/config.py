"""PandaConfig: every parameter of one recorded episode of the Panda pushing the puck (the
world's randomisation, the sensors, the demonstrator), checked when built. record's settings
when `--robot panda`."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, fields
from typing import Any

from sas_pipe.errors import ConfigError
from sas_pipe.settings import StageSettings, setting


def _f(default: Any, help: str, lo: float | None = None, hi: float | None = None) -> Any:
    return setting(default, help[:1].upper() + help[1:] + "."
                   + (f" In [{lo:g}, {hi:g}]." if lo is not None else ""), lo=lo, hi=hi)


@dataclass(frozen=True)
class PandaConfig(StageSettings):
    """Settings of one recording batch of the Panda's task (and of the episodes evaluate
    restores)."""

    SECTION = "record"

    control_rate_hz: float = _f(20.0, "control (and logging) rate of the demonstrator", 5.0, 120.0)
    physics_rate_hz: float = _f(240.0, "fixed physics time step rate; a multiple of the control "
                                "rate", 120.0, 1000.0)
    camera_rate_hz: float = _f(10.0, "overhead camera frame rate; divides the control rate",
                               1.0, 120.0)
    joint_noise_rad: float = _f(0.0005, "std of the joint encoder noise", 0.0, 0.1)
    puck_x_m: float = _f(0.55, "mean distance of the puck ahead of the base", 0.4, 0.7)
    puck_jitter_m: float = _f(0.08, "uniform +- jitter of the puck's x and y", 0.0, 0.15)
    push_distance_m: float = _f(0.16, "mean distance from the puck to the target", 0.08, 0.3)
    push_distance_jitter_m: float = _f(0.03, "uniform +- jitter of that distance", 0.0, 0.06)
    push_heading_jitter_rad: float = _f(0.7, "uniform +- jitter of the push direction around "
                                        "+y or -y (the side is drawn)", 0.0, 1.5)
    command_noise_frac: float = _f(0.05, "std of white Gaussian noise added each control step "
                                   "to the driven joints' velocity commands, as a fraction of "
                                   "their limit; logged as sent (DART)", 0.0, 0.5)
    max_duration_s: float = _f(25.0, "a demonstration that has not finished by then fails",
                               5.0, 120.0)
    save_segment_states: bool = _f(True, "attach the simulator state at every skill's start")

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ("bool", bool):
                if not isinstance(value, bool):
                    raise ConfigError(f.name, value, "true or false")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f.name, value, "a number")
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
        return max(1, round(self.physics_rate_hz / self.control_rate_hz))

    @property
    def camera_every(self) -> int:
        return max(1, round(self.control_rate_hz / self.camera_rate_hz))

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

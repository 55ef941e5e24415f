"""PandaConfig: every parameter of one recorded episode of the Panda pushing the puck (the
world's randomisation, the sensors, the demonstrator), checked when built. record's settings
when `--robot panda`."""

from __future__ import annotations

from dataclasses import dataclass

from sas_pipe.robot.simconfig import SimConfig, bounded

_f = bounded   # a setting with the bounds SimConfig checks


@dataclass(frozen=True)
class PandaConfig(SimConfig):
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

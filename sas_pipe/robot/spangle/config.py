"""SpangleConfig: every parameter of one recorded episode of Spangle opening the door (the world,
the sensors, the demonstrator), with units in the names, checked when built. The record stage's
settings are these (`sas_pipe.record.SpangleConfig`); its own options are record()'s arguments."""

from __future__ import annotations

from dataclasses import dataclass

from sas_pipe.robot.simconfig import SimConfig, bounded
from sas_pipe.robot.spangle.constants import CAMERA_HEIGHT_PX, CAMERA_WIDTH_PX

_f = bounded   # a setting with the bounds SimConfig checks


@dataclass(frozen=True)
class SpangleConfig(SimConfig):
    """Settings of one recording batch (and of the episodes evaluate and refine restore). Every field is validated in __post_init__."""

    SECTION = "record"

    control_rate_hz: float = _f(20.0, "control (and logging) rate of the demonstrator", 1.0, 240.0)
    physics_rate_hz: float = _f(240.0, "fixed physics time step rate; a multiple of the control rate",
                                60.0, 2000.0)
    cameras: bool = _f(True, "render and log the stereo camera pair")
    camera_rate_hz: float = _f(10.0, "camera frame rate; divides the control rate", 0.5, 240.0)
    image_width_px: int = _f(CAMERA_WIDTH_PX, "camera image width", 16, 1280)
    image_height_px: int = _f(CAMERA_HEIGHT_PX, "camera image height", 12, 960)
    camera_vfov_deg: float = _f(70.0, "camera vertical field of view", 20.0, 120.0)
    camera_gain_noise: float = _f(0.02, "std of the per-frame exposure gain noise (fraction)",
                                  0.0, 0.5)
    camera_noise_levels: float = _f(0.0, "std of per-pixel Gaussian noise, in 8-bit levels "
                                         "(off by default: it makes every PNG ~4x larger)",
                                    0.0, 50.0)
    sonar_rays_per_cone: int = _f(5, "rays cast per sonar cone", 1, 32)
    sonar_cone_deg: float = _f(20.0, "full opening angle of one sonar's cone", 0.0, 60.0)
    sonar_noise_m: float = _f(0.01, "std of the sonar's additive range noise", 0.0, 1.0)
    sonar_noise_frac: float = _f(0.01, "std of the sonar's range-proportional noise (fraction)",
                                 0.0, 0.5)
    joint_noise_rad: float = _f(0.0005, "std of joint encoder noise (rad, or m for fingers)",
                                0.0, 0.1)
    door_distance_m: float = _f(4.0, "mean distance from the start to the door wall", 1.5, 5.0)
    door_distance_jitter_m: float = _f(0.15, "uniform +- jitter of the door wall distance", 0.0, 0.5)
    door_lateral_jitter_m: float = _f(0.3, "uniform +- jitter of the door along the wall", 0.0, 0.6)
    handle_height_m: float = _f(0.60, "mean height of the handle's pivot above the floor", 0.5, 0.7)
    handle_height_jitter_m: float = _f(0.04, "uniform +- jitter of the handle height", 0.0, 0.05)
    start_jitter_m: float = _f(0.3, "uniform +- jitter of the start position (x and y)", 0.0, 0.5)
    start_yaw_jitter_rad: float = _f(0.35, "uniform +- jitter of the start heading", 0.0, 0.8)
    command_noise_frac: float = _f(0.02, "std of white Gaussian noise added each control step to the "
                                        "commands of the controller the demonstrator is running "
                                        "(the base's in approach, push and traverse, the arm "
                                        "joints' in grasp, turn and reposition), as a fraction "
                                        "of each command's limit; logged as sent (DART)",
                                   0.0, 0.5)
    gripper_noise_frac: float = _f(0.0, "std of the same noise on the gripper's set-point in the "
                                        "arm's segments (grasp, turn, reposition), as a fraction "
                                        "of its opening range; off by default (an experiment: "
                                        "docs/record.md, \"Command noise\")", 0.0, 0.5)
    push_past_rad: float = _f(0.03, "the demonstrator pushes the door this far past the pass angle "
                                   "before it lets go (the goal test stays the pass angle): the "
                                   "margin a policy fitted to its pushes needs (docs/evaluate.md, "
                                   "\"Why push fails\"); 0 is the demonstrator before 23 Dec; "
                                   "past about 0.04 the fingertips slide off the panel first",
                              0.0, 0.3)
    min_segment_steps: int = _f(40, "minimum length of every skill segment, in control steps",
                                1, 1000)
    max_duration_s: float = _f(90.0, "a demonstration that has not finished by then fails",
                               5.0, 600.0)
    save_segment_states: bool = _f(True, "attach the simulator state at every segment start")

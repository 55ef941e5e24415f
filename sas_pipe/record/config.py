"""RecordConfig: record's settings are the parameters of the robot's episode (Spangle's world,
sensors and demonstrator: sas_pipe/robot/config.py); the stage's own options (demos, seed,
keep_failed) are arguments of `record()`."""

from sas_pipe.robot.spangle.config import SpangleConfig as RecordConfig

__all__ = ["RecordConfig"]

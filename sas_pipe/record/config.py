"""RecordConfig: record's settings are the parameters of the robot's episode (its world, sensors
and demonstrator: the registered robot's `config_class`); this is the default robot's, whose
fields are `sas-pipe record`'s options. The stage's own options (demos, seed, keep_failed,
robot) are arguments of `record()`."""

from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS

RecordConfig = ROBOTS[DEFAULT_ROBOT].config_class

__all__ = ["RecordConfig"]

"""Spangle's synthetic logs and references, for the tests and the benchmarks alike: Spangle's
own test data (its topics, frames, door geometry and blob colours), so they live in its package
and the rest of sas_pipe never names it (`sas_pipe.testing` keeps the robot-free helpers).

- `messages`: plain-dict ROS 2 messages of Spangle's channels, mcap-ros2-support's reader and
  writer (an encoder independent of sas_pipe.logs);
- `logwriter`: the one synthetic-log writer (steps of messages -> an MCAP file);
- `featurize_log`, `report_log`: the two synthetic demonstrations (featurize's and report's
  tests), every value a closed-form function of the step;
- `featurize_truth`: featurize checked against the simulator's truth on recorded logs.
"""

"""Synthetic inputs and independent references, for the tests and the benchmarks alike.

As `numpy.testing`, a part of the package rather than of tests/, so that benchmarks/ builds its
synthetic runs from the same code the tests check and never imports tests/:

- `messages`: plain-dict ROS 2 messages of the Spangle channels, mcap-ros2-support's reader and
  writer (an encoder independent of sas_pipe.logs);
- `logwriter`: the one synthetic-log writer (steps of messages -> an MCAP file);
- `featurize_log`, `report_log`: the two synthetic demonstrations (featurize's and report's
  tests), every value a closed-form function of the step;
- `runs.make_run`: a run directory of synthetic logs and feature tables;
- `featurize_truth`: featurize checked against the simulator's truth on recorded logs;
- `toy_tasks`: small episode functions with known answers for the refine loop.
"""

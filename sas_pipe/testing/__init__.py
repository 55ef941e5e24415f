"""Synthetic inputs and independent references, for the tests and the benchmarks alike.

As `numpy.testing`, a part of the package rather than of tests/, so that benchmarks/ builds its
synthetic runs from the same code the tests check and never imports tests/. Nothing here names
a robot; a robot's synthetic logs are its own package's (Spangle's:
`sas_pipe.robot.spangle.testing`, its messages, log writer and synthetic demonstrations):

- `synthetic`: synthetic feature tables with known answers;
- `runs.make_run`: a run directory of synthetic logs and feature tables;
- `toy_tasks`: small episode functions with known answers for the refine loop.
"""

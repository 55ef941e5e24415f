"""Imported first (before numpy, polars or the simulator) by the benchmarks that time CPU work or
compare runs: one thread per library, so a figure is one core's and two runs side by side do not
compete inside each other's thread pools."""

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "POLARS_MAX_THREADS",
             "RAYON_NUM_THREADS"):
    os.environ[_var] = "1"

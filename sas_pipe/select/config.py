"""SelectConfig: select's settings are the fit's (sas_pipe/model/config.py), named here as the
stage's config like every other stage's."""

from sas_pipe.model.config import SelectConfig

__all__ = ["TASK_MODULE", "WORKER_BASE_MB", "WORKER_PRELOAD", "SelectConfig",
           "worker_memory_mb"]

# The module of select's task functions: what its workers import while they wait for their
# first task (Engine.warm).
TASK_MODULE = "sas_pipe.fitting.tasks"

# What the fork server of select's workers imports once (sas_pipe.engine.Engine's preload):
# the task module, the solves' scipy.linalg (which the task module imports on first use,
# sas_pipe.model.linalg: the driver never needs it) and the tables' reader (pyarrow.parquet,
# and pyarrow.dataset, which its first read imports), instead of each spawned worker
# importing them (about 0.7 s of CPU each) on the two cores the driver's own import and
# screening share. None starts a thread.
WORKER_PRELOAD = (TASK_MODULE, "scipy.linalg", "pyarrow.parquet", "pyarrow.dataset")

# What one select worker holds at its peak, beyond a trend task's budget (cfg.trend_memory_mb,
# the largest of its tasks): the interpreter with numpy, polars and scipy imported (about
# 200 MB resident). The default number of workers is capped so that they fit in the memory
# the machine has available (sas_pipe.engine.default_workers).
WORKER_BASE_MB = 256.0


def worker_memory_mb(cfg: SelectConfig) -> float:
    return cfg.trend_memory_mb + WORKER_BASE_MB

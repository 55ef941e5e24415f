"""SelectConfig: select's settings are the fit's (sas_pipe/model/config.py), named here as the
stage's config like every other stage's."""

from sas_pipe.model.config import SelectConfig

__all__ = ["TASK_MODULE", "WORKER_BASE_MB", "SelectConfig", "worker_memory_mb"]

# The module of select's task functions: what its workers import while they wait for their
# first task (Engine.warm).
TASK_MODULE = "sas_pipe.fitting.tasks"

# What one select worker holds at its peak, beyond a trend task's budget (cfg.trend_memory_mb,
# the largest of its tasks): the interpreter with numpy, polars and scipy imported (about
# 200 MB resident). The default number of workers is capped so that they fit in the memory
# the machine has available (sas_pipe.engine.default_workers).
WORKER_BASE_MB = 256.0


def worker_memory_mb(cfg: SelectConfig) -> float:
    return cfg.trend_memory_mb + WORKER_BASE_MB

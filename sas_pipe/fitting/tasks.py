"""One task function for select's solves and trends, so that both go to the workers as one
batch: a worker that ends its trend task takes solves while another's trend task runs, and
no phase waits for the slowest task of the one before."""

from __future__ import annotations

from sas_pipe.fitting.mapreduce import FitGroup, FitResult, fit_group_task
from sas_pipe.fitting.trends import TrendItem, TrendResult, trend_task


def solve_task(item: FitGroup | TrendItem) -> list[FitResult] | list[TrendResult]:
    """A FitGroup's results (fit_group_task) or a TrendItem's (trend_task)."""
    if isinstance(item, TrendItem):
        return trend_task(item)
    return fit_group_task(item)

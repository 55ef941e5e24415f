"""One tiny real run, made once per session from the suite's shared recordings (seeds 0 and 1,
the default config with cameras): demo-000000 is featurized and selected on; demo-000001 is
the held-out demonstration, in RUN/evaluate/logs."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from sas_pipe.abstractions.featurize import featurize
from sas_pipe.select.config import SelectConfig
from sas_pipe.select.stage import select

DEMO = "demo-000000"
HELDOUT = "demo-000001"


@pytest.fixture(scope="session")
def run_dir(recorded_logs, tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("evaluate") / "run"
    (run / "logs").mkdir(parents=True)
    (run / "evaluate" / "logs").mkdir(parents=True)
    shutil.copy(recorded_logs / f"{DEMO}.mcap", run / "logs")
    shutil.copy(recorded_logs / f"{HELDOUT}.mcap", run / "evaluate" / "logs")
    featurize(run)
    select(run, SelectConfig(trends=False))
    return run


@pytest.fixture(scope="session")
def demo(run_dir):
    """(DemoLog, DemoTrack) of the run's fitted demonstration."""
    from sas_pipe.evaluate.stage import load_start_log

    return load_start_log(str(run_dir / "logs" / f"{DEMO}.mcap"))


def policy_segment(run_dir: Path) -> str:
    """The segment the policy tests run: turn (the shortest) if the selection chose a space for
    it, else the first segment that has one. With the absolute-command motor programs the turn
    has none: the demonstrator rolls the wrist at its PID's saturated rate, a command whose
    spread is below select's 2% activity threshold."""
    import polars as pl

    sel = pl.read_parquet(run_dir / "selection" / "selection.parquet").filter(pl.col("selected"))
    chosen = set(sel["segment"].to_list())
    return next(s for s in ("turn", "reposition", "grasp", "approach", "push", "traverse")
                if s in chosen)

"""One tiny real run, made once per session from the suite's shared recordings (seeds 0 and 1,
the default config with cameras): demo-000000 is featurized and selected on; demo-000001 is
the held-out demonstration, in RUN/evaluate/logs."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

DEMO = "demo-000000"
HELDOUT = "demo-000001"


@pytest.fixture(scope="session")
def run_dir(selected_run, tmp_path_factory) -> Path:
    """The session's selected run (tests/conftest.py), copied: evaluate's tests write into it."""
    return Path(shutil.copytree(selected_run, tmp_path_factory.mktemp("evaluate") / "run"))


@pytest.fixture(scope="session")
def demo(run_dir):
    """(DemoLog, DemoTrack) of the run's fitted demonstration."""
    from sas_pipe.evaluate.tasks import load_start_log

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


def policy_fit(run_dir: Path):
    """policy_segment's chosen fit: (segment, Fit)."""
    import polars as pl

    from sas_pipe.artifacts.selection import load_fits, load_selection

    segment = policy_segment(run_dir)
    sel = load_selection(run_dir)
    name = sel.filter((pl.col("segment") == segment) & pl.col("selected"))["abstraction"][0]
    return segment, load_fits(run_dir)[(segment, name)]

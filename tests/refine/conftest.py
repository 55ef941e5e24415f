"""One tiny real run for refine, made once per session from the suite's shared recordings:
demo-000000 is featurized and selected on, demo-000001 is the held-out start (RUN/evaluate/logs),
as in tests/evaluate."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from sas_pipe.abstractions.featurize import featurize
from sas_pipe.select.config import SelectConfig
from sas_pipe.select.stage import select

HELDOUT = "demo-000001"


@pytest.fixture(scope="session")
def selected_run(recorded_logs, tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("refine") / "run"
    (run / "logs").mkdir(parents=True)
    (run / "evaluate" / "logs").mkdir(parents=True)
    shutil.copy(recorded_logs / "demo-000000.mcap", run / "logs")
    shutil.copy(recorded_logs / f"{HELDOUT}.mcap", run / "evaluate" / "logs")
    featurize(run)
    select(run, SelectConfig(trends=False, bootstrap_draws=0))
    return run


@pytest.fixture
def run_copy(selected_run, tmp_path) -> Path:
    """A fresh copy of the selected run (tests that write RUN/refine)."""
    dst = tmp_path / "run"
    shutil.copytree(selected_run, dst)
    return dst

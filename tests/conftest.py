"""Fixtures shared across the stages' tests.

`recorded_logs`: two real default demonstrations (seeds 0 and 1), recorded once per test
session, because a recording costs seconds of simulation. Tests copy them into their own run
directory (`real_run`) and never write into the shared one.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from sas_pipe import constants as C
from sas_pipe.engine import EngineConfig

RECORDED_SEEDS = (0, 1)


@pytest.fixture(scope="session")
def recorded_logs(tmp_path_factory) -> Path:
    """RUN/logs of a run with the default demonstrations of RECORDED_SEEDS (read-only)."""
    from sas_pipe.record.pipeline import record

    run = tmp_path_factory.mktemp("recorded")
    summary = record(run, None, EngineConfig(workers=2, progress=False),
                     demos=len(RECORDED_SEEDS), seed=RECORDED_SEEDS[0])
    assert summary.failed == 0, summary.line()
    return run / C.LOGS_DIR


@pytest.fixture
def real_run(recorded_logs, tmp_path) -> Path:
    """A fresh run directory holding copies of the recorded logs."""
    run = tmp_path / "run"
    shutil.copytree(recorded_logs, run / C.LOGS_DIR)
    return run

"""One tiny real run, made once per session: one recorded demonstration (seed 0, the default
config with cameras), its feature table and a selection over it."""

from __future__ import annotations

from pathlib import Path

import pytest

from sas_pipe.abstractions.featurize import featurize
from sas_pipe.record.pipeline import record
from sas_pipe.select.config import SelectConfig
from sas_pipe.select.stage import select

DEMO = "demo-000000"


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("evaluate") / "run"
    summary = record(run, demos=1, seed=0)
    assert summary.succeeded == 1, summary.line()
    featurize(run)
    select(run, SelectConfig(trends=False))
    return run


@pytest.fixture(scope="session")
def demo(run_dir):
    """(DemoLog, DemoTrack) of the run's demonstration."""
    from sas_pipe.evaluate.stage import _load

    return _load(str(run_dir / "logs" / f"{DEMO}.mcap"))

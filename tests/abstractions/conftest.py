"""Factories for synthetic runs: RUN/logs/*.mcap written by tests/abstractions/synthlog.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.abstractions.synthlog import LogSpec, write_log


@pytest.fixture
def make_run(tmp_path):
    """make_run(spec, spec, ...) -> a run directory with one log per spec (named by demo_id)."""

    def make(*specs: LogSpec) -> Path:
        run = tmp_path / "run"
        (run / "logs").mkdir(parents=True, exist_ok=True)
        for spec in specs or (LogSpec(),):
            write_log(run / "logs" / f"{spec.demo_id}.mcap", spec)
        return run

    return make

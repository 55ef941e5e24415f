"""Factories for synthetic runs: RUN/logs/*.mcap written by sas_pipe/robot/spangle/testing/featurize_log.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from sas_pipe.robot.spangle.testing.featurize_log import LogSpec
from sas_pipe.testing import runs


@pytest.fixture
def make_run(tmp_path):
    """make_run(spec, spec, ...) -> a run directory with one log per spec (named by demo_id)."""

    def make(*specs: LogSpec) -> Path:
        return runs.make_run(tmp_path / "run", logs=specs or (LogSpec(),))

    return make

"""refine's tests run on the session's selected run (tests/conftest.py `selected_run`:
demo-000000 featurized and selected on, demo-000001 the held-out start in RUN/evaluate/logs),
shared with tests/evaluate."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

HELDOUT = "demo-000001"


@pytest.fixture
def run_copy(selected_run, tmp_path) -> Path:
    """A fresh copy of the selected run (tests that write RUN/refine)."""
    dst = tmp_path / "run"
    shutil.copytree(selected_run, dst)
    return dst

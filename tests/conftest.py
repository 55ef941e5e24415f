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
from sas_pipe import engine as engine_module
from sas_pipe.engine import EngineConfig

RECORDED_SEEDS = (0, 1)


@pytest.fixture(autouse=True)
def ray_only_in_slow_tests(request, monkeypatch):
    """Starting Ray takes seconds: a test that does must carry the `slow` marker (so that
    `-m "not slow"` is a quick pass), and one that does not fails here instead."""
    if request.node.get_closest_marker("slow") is None:
        original = engine_module._ray_backend

        def refuse(*args, **kwargs):
            try:
                import ray  # noqa: F401
            except ImportError:   # the missing-Ray path starts nothing: let it say so
                return original(*args, **kwargs)
            raise AssertionError(f"{request.node.nodeid} starts Ray: mark it @pytest.mark.slow")

        monkeypatch.setattr(engine_module, "_ray_backend", refuse)


@pytest.fixture(scope="session")
def recorded_logs(tmp_path_factory) -> Path:
    """RUN/logs of a run with the default demonstrations of RECORDED_SEEDS (read-only)."""
    from sas_pipe.record.stage import record

    run = tmp_path_factory.mktemp("recorded")
    summary = record(run, None, EngineConfig(workers=2, progress=False),
                     demos=len(RECORDED_SEEDS), seed=RECORDED_SEEDS[0])
    assert summary.failed == 0, summary.line()
    return run / C.LOGS_DIR


@pytest.fixture(scope="session")
def selected_run(recorded_logs, tmp_path_factory) -> Path:
    """A tiny real run made once per session (read-only; copy it to write into it):
    demo-000000 featurized and selected on (no trends), demo-000001 the held-out
    demonstration in RUN/evaluate/logs. evaluate's and refine's tests share it."""
    from sas_pipe.abstractions.stage import featurize
    from sas_pipe.select.config import SelectConfig
    from sas_pipe.select.stage import select

    run = tmp_path_factory.mktemp("selected") / "run"
    (run / C.LOGS_DIR).mkdir(parents=True)
    (run / "evaluate" / C.LOGS_DIR).mkdir(parents=True)
    shutil.copy(recorded_logs / "demo-000000.mcap", run / C.LOGS_DIR)
    shutil.copy(recorded_logs / "demo-000001.mcap", run / "evaluate" / C.LOGS_DIR)
    featurize(run)
    select(run, SelectConfig(trends=False))
    return run


@pytest.fixture
def real_run(recorded_logs, tmp_path) -> Path:
    """A fresh run directory holding copies of the recorded logs."""
    run = tmp_path / "run"
    shutil.copytree(recorded_logs, run / C.LOGS_DIR)
    return run

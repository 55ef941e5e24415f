"""Fixtures shared across the stages' tests.

`recorded_logs`: two real default demonstrations (seeds 0 and 1), recorded once per test
session, because a recording costs seconds of simulation (once for all pytest-xdist workers:
`shared_between_workers`). Tests copy them into their own run directory (`real_run`) and never
write into the shared one.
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


@pytest.fixture(scope="session", autouse=True)
def one_worker_unless_told():
    """A stage called without an engine gets one worker per usable core (sas_pipe.engine.
    default_workers); under pytest-xdist the cores are taken by the test processes already,
    and a pool spawned per stage call would cost seconds of imports each. The tests of the
    default itself patch `usable_cores` again (tests/test_engine.py)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(engine_module, "usable_cores", lambda: 1)
        yield


def shared_between_workers(tmp_path_factory, name: str, build) -> Path:
    """`build(dir)` run once per test session, its directory returned.

    Under pytest-xdist every worker process has its own session fixtures, so a recording
    would be made once per worker; here the first worker to get the lock builds it in the
    session's shared temporary directory and the others wait and reuse it. Without xdist
    this is a plain mktemp (the shared parent would hold earlier sessions' directories)."""
    import fcntl
    import os

    if "PYTEST_XDIST_WORKER" not in os.environ:
        out = tmp_path_factory.mktemp(name)
        build(out)
        return out
    root = tmp_path_factory.getbasetemp().parent   # this session's, shared by its workers
    out, done = root / name, root / f"{name}.done"
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            shutil.rmtree(out, ignore_errors=True)   # a worker that failed mid-build
            out.mkdir()
            build(out)
            done.touch()
    return out


@pytest.fixture(scope="session")
def recorded_logs(tmp_path_factory) -> Path:
    """RUN/logs of a run with the default demonstrations of RECORDED_SEEDS (read-only)."""
    from sas_pipe.record.stage import record

    def build(run: Path) -> None:
        summary = record(run, None, EngineConfig(workers=2, progress=False),
                         demos=len(RECORDED_SEEDS), seed=RECORDED_SEEDS[0])
        assert summary.failed == 0, summary.line()

    return shared_between_workers(tmp_path_factory, "recorded", build) / C.LOGS_DIR


@pytest.fixture(scope="session")
def selected_run(recorded_logs, tmp_path_factory) -> Path:
    """A tiny real run made once per session (read-only; copy it to write into it):
    demo-000000 featurized and selected on (no trends), demo-000001 the held-out
    demonstration in RUN/evaluate/logs. evaluate's and refine's tests share it."""
    from sas_pipe.featurize.stage import featurize
    from sas_pipe.model.config import SelectConfig
    from sas_pipe.select.stage import select

    def build(parent: Path) -> None:
        run = parent / "run"
        (run / C.LOGS_DIR).mkdir(parents=True)
        (run / "evaluate" / C.LOGS_DIR).mkdir(parents=True)
        shutil.copy(recorded_logs / "demo-000000.mcap", run / C.LOGS_DIR)
        shutil.copy(recorded_logs / "demo-000001.mcap", run / "evaluate" / C.LOGS_DIR)
        featurize(run)
        select(run, SelectConfig(trends=False))

    return shared_between_workers(tmp_path_factory, "selected", build) / "run"


@pytest.fixture
def real_run(recorded_logs, tmp_path) -> Path:
    """A fresh run directory holding copies of the recorded logs."""
    run = tmp_path / "run"
    shutil.copytree(recorded_logs, run / C.LOGS_DIR)
    return run

"""Shared fixtures: one small synthetic run (2 demonstrations), featurized by the real stage,
with a selection in select's layout, reported once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from sas_pipe.engine import EngineConfig
from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.featurize.stage import featurize
from sas_pipe.robot.spangle.testing.report_log import DemoSpec
from sas_pipe.testing.runs import make_run
from tests.report.synth_selection import write_selection

DEMOS = (DemoSpec("demo_0000", 60), DemoSpec("demo_0001", 66))


@pytest.fixture(scope="session", autouse=True)
def rerun_strict():
    """Anything Rerun would only warn about (a mismatched column, a bad value) fails a test."""
    import rerun as rr

    was = rr.strict_mode()
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(was)


def build_run(run_dir: Path, *, selection: bool = True) -> Path:
    make_run(run_dir, logs=DEMOS)
    featurize(run_dir, FeaturizeConfig(), EngineConfig(progress=False))
    if selection:
        write_selection(run_dir)
    return run_dir


@pytest.fixture(scope="session")
def reported_run(tmp_path_factory):
    """(run_dir, ReportResult) for the shared run, figures included."""
    from sas_pipe.report.config import ReportConfig
    from sas_pipe.report.stage import report

    run_dir = build_run(tmp_path_factory.mktemp("report_run"))
    return run_dir, report(run_dir, ReportConfig())


@pytest.fixture(scope="session")
def unreported_run(tmp_path_factory):
    """A run with logs, features and a selection, not yet reported (copy it before writing)."""
    return build_run(tmp_path_factory.mktemp("base_run"))


def reported_with(base_run: Path, tmp_path_factory, name: str, write):
    """(run, what `write(run)` returned, ReportResult): a copy of `base_run` with another
    stage's outputs written into it by `write`, then reported (no figures)."""
    import shutil

    from sas_pipe.report.config import ReportConfig
    from sas_pipe.report.stage import report

    run = tmp_path_factory.mktemp(name) / "run"
    shutil.copytree(base_run, run)
    written = write(run)
    return run, written, report(run, ReportConfig(figures=False))


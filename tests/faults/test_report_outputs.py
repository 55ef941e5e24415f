"""report replaces report/ whole: no stale figures, a failed report keeps the last good one,
and a selection made from another set of tables is refused."""

from __future__ import annotations

import shutil

import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.cli import main
from tests.report.conftest import DEMOS


@pytest.fixture
def run_copy(unreported_run, tmp_path):
    return shutil.copytree(unreported_run, tmp_path / "run")


def _report(*args):
    return CliRunner().invoke(main, ["report", *map(str, args)])


def _files(d):
    return sorted(str(p.relative_to(d)) for p in d.rglob("*") if p.is_file())


@pytest.mark.fault("report --no-figures after a report with figures",
                   "report/ holds only the new recording and summary")
def test_no_figures_leaves_no_figures_of_an_earlier_report(run_copy):
    assert _report(run_copy).exit_code == 0
    assert list((run_copy / C.REPORT_DIR / "figures").glob("*.png"))
    result = _report(run_copy, "--no-figures")
    assert result.exit_code == 0, result.output
    assert _files(run_copy / C.REPORT_DIR) == ["report.rrd", "summary.md"]


@pytest.mark.fault("the disk fills while report writes its figures",
                   "one line; the previous report byte-identical; no temp directory")
def test_a_failed_report_keeps_the_previous_one(run_copy, monkeypatch):
    assert _report(run_copy, "--no-figures").exit_code == 0
    before = {f: (run_copy / C.REPORT_DIR / f).read_bytes() for f in _files(run_copy /
                                                                             C.REPORT_DIR)}
    from sas_pipe.report import figures

    def full_disk(*_a, **_k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(figures, "_save", full_disk)   # every figure is saved through it
    result = _report(run_copy)
    assert result.exit_code != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0], result.stderr
    after = {f: (run_copy / C.REPORT_DIR / f).read_bytes() for f in _files(run_copy /
                                                                            C.REPORT_DIR)}
    assert after == before
    assert not list(run_copy.glob(".tmp-*"))


@pytest.mark.fault("the first report of a run fails",
                   "no report/ directory is left")
def test_a_failed_first_report_leaves_no_report_dir(run_copy, monkeypatch):
    from sas_pipe.report import figures

    monkeypatch.setattr(figures, "_save",
                        lambda *a, **k: (_ for _ in ()).throw(OSError(13, "Permission denied")))
    assert _report(run_copy).exit_code != 0
    assert not (run_copy / C.REPORT_DIR).exists()


@pytest.mark.fault("a feature table removed after select ran",
                   "report refuses in one line: the selection is out of date, run select")
def test_selection_from_another_set_of_tables_is_refused(run_copy):
    selected = CliRunner().invoke(main, ["select", str(run_copy), "--no-trends"])
    assert selected.exit_code == 0, selected.output
    (run_copy / C.FEATURES_DIR / f"{DEMOS[1].demo_id}.parquet").unlink()
    result = _report(run_copy)
    assert result.exit_code != 0
    line = result.stderr.strip()
    assert "the selection is out of date (1 table(s) removed since" in line
    assert f"sas-pipe select {run_copy}" in line and "\n" not in line
    assert not (run_copy / C.REPORT_DIR).exists()

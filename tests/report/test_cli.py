"""`sas-pipe report`: missing inputs name the stage to run, in one line, and write nothing."""

from __future__ import annotations

import shutil

import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.cli import main
from tests.report.conftest import DEMOS


def _run(*args):
    return CliRunner().invoke(main, ["report", *map(str, args)])


def _one_line_error(result, *needles):
    assert result.exit_code != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    assert "Traceback" not in result.output
    for n in needles:
        assert n in lines[0], lines[0]


@pytest.fixture
def run_copy(unreported_run, tmp_path):
    return shutil.copytree(unreported_run, tmp_path / "run")


def test_without_selection_says_run_select_first(run_copy):
    shutil.rmtree(run_copy / C.SELECTION_DIR)
    result = _run(run_copy)
    _one_line_error(result, "sas-pipe select", "first")
    assert not (run_copy / C.REPORT_DIR).exists()


def test_incomplete_selection_says_run_select_first(run_copy):
    (run_copy / C.SELECTION_DIR / "selection.parquet").unlink()
    _one_line_error(_run(run_copy), "sas-pipe select")


def test_without_features_says_run_featurize_first(run_copy):
    shutil.rmtree(run_copy / C.FEATURES_DIR)
    _one_line_error(_run(run_copy), "sas-pipe featurize", "first")


def test_without_logs_says_run_record_first(run_copy):
    shutil.rmtree(run_copy / C.LOGS_DIR)
    _one_line_error(_run(run_copy), "sas-pipe record", "first")


def test_missing_run_dir(tmp_path):
    _one_line_error(_run(tmp_path / "nope"), "no such run directory")


def test_unknown_demo_lists_the_known_ones(run_copy):
    _one_line_error(_run(run_copy, "--demo", "demo_9999"), "demo_9999", DEMOS[0].demo_id)


def test_damaged_log_is_named(run_copy):
    log = run_copy / C.LOGS_DIR / f"{DEMOS[0].demo_id}.mcap"
    log.write_bytes(log.read_bytes()[:200])
    _one_line_error(_run(run_copy), str(log))
    assert not (run_copy / C.REPORT_DIR / "report.rrd").exists()


def test_writes_the_recording_and_prints_its_path(run_copy, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = _run(run_copy, "--demo", DEMOS[1].demo_id, "--no-figures", "--spawn")
    assert result.exit_code == 0, result.output
    rrd = run_copy / C.REPORT_DIR / "report.rrd"
    assert result.stdout.strip().splitlines()[-1] == str(rrd)
    assert "no display" in result.stderr  # --spawn without a display: says so, does not fail
    assert rrd.stat().st_size > 0
    assert (run_copy / C.REPORT_DIR / "summary.md").read_text().startswith("# sas-pipe")
    leftovers = [p for p in (run_copy / C.REPORT_DIR).rglob(".tmp-*")]
    assert not leftovers
    import json
    manifest = json.loads((run_copy / C.MANIFEST_FILE).read_text())
    assert manifest["stages"]["report"]["demo_id"] == DEMOS[1].demo_id


def test_features_without_the_fitted_columns_are_named(run_copy):
    import polars as pl

    path = run_copy / C.FEATURES_DIR / f"{DEMOS[0].demo_id}.parquet"
    frame = pl.read_parquet(path)
    meta = pl.read_parquet_metadata(path)
    meta.pop("ARROW:schema", None)
    frame.drop("s.blob.door.x").write_parquet(path, metadata=meta)
    _one_line_error(_run(run_copy), "s.blob.door.x", "featurize and select the same run")
    assert not (run_copy / C.REPORT_DIR / "report.rrd").exists()


def test_config_is_checked():
    from sas_pipe.errors import ConfigError
    from sas_pipe.report.config import ReportConfig

    with pytest.raises(ConfigError, match="blob_camera"):
        ReportConfig(blob_camera="middle")
    with pytest.raises(ConfigError, match="demo_id"):
        ReportConfig(demo_id="../x")


def test_segments_auto_on_a_recorded_selection_is_one_line_and_writes_nothing(run_copy):
    result = _run(run_copy, "--segments", "auto")
    _one_line_error(result, "made on the recorded segments", "--segments recorded")
    assert not (run_copy / C.REPORT_DIR).exists()


def test_a_selection_from_before_the_learning_curve_says_run_select_again(run_copy):
    (run_copy / C.SELECTION_DIR / "curve.parquet").unlink()
    _one_line_error(_run(run_copy), "curve.parquet", "sas-pipe select")
    assert not (run_copy / C.REPORT_DIR).exists()


def test_report_shows_progress_on_a_terminal(run_copy, monkeypatch):
    """The bar the engine's batches draw: on a terminal it names each step and counts the
    figures; -q or a pipe draws none."""
    import io

    from sas_pipe.report.config import ReportConfig
    from sas_pipe.report.stage import report

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    err = Terminal()
    monkeypatch.setattr("sys.stderr", err)
    result = report(run_copy, ReportConfig(), progress=True)
    shown = err.getvalue()
    n = len(result.figures) + 2
    assert "report" in shown and f"{n}/{n}" in shown
    for step in ("blob detection", "figures", "recording"):
        assert step in shown
    quiet = Terminal()
    monkeypatch.setattr("sys.stderr", quiet)
    report(run_copy, ReportConfig(), progress=False, force=True)
    assert quiet.getvalue() == ""

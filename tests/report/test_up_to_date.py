"""A report made from the same inputs, settings and code is not made again: nothing is written."""

from __future__ import annotations

import shutil

import pyarrow.parquet as pq

from sas_pipe import constants as C
from sas_pipe.report import stage
from sas_pipe.report.config import ReportConfig
from sas_pipe.report.stage import report

CFG = ReportConfig(figures=False)


def _snapshot(run) -> dict:
    """Every file of report/ and the manifest: its bytes and modification time."""
    files = [*sorted(p for p in (run / C.REPORT_DIR).rglob("*") if p.is_file()),
             run / C.MANIFEST_FILE]
    return {str(p.relative_to(run)): (p.read_bytes(), p.stat().st_mtime_ns) for p in files}


def _copy(unreported_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(unreported_run, run)
    return run


def test_a_rerun_with_nothing_changed_writes_nothing(unreported_run, tmp_path):
    run = _copy(unreported_run, tmp_path)
    first = report(run, CFG)
    assert not first.up_to_date
    before = _snapshot(run)
    again = report(run, CFG)
    assert again.up_to_date
    assert (again.recording, again.summary, again.figures, again.demo_id) == (
        first.recording, first.summary, first.figures, first.demo_id)
    assert _snapshot(run) == before                  # byte-identical, mtimes unchanged
    # opening the viewer is not content (report(spawn=True) would open one here)
    assert stage._key_config(CFG.replace(spawn=True)) == stage._key_config(CFG)
    forced = report(run, CFG, force=True)
    assert not forced.up_to_date
    rrd = str(first.recording.relative_to(run))
    assert _snapshot(run)[rrd][1] != before[rrd][1]   # written again


def test_a_changed_input_setting_or_code_makes_it_again(unreported_run, tmp_path, monkeypatch):
    run = _copy(unreported_run, tmp_path)
    report(run, CFG)
    assert report(run, CFG).up_to_date
    trends = run / C.SELECTION_DIR / "trends.parquet"      # an input's bytes
    pq.write_table(pq.read_table(trends), trends, compression="gzip")
    assert not report(run, CFG).up_to_date
    assert report(run, CFG).up_to_date
    other = CFG.replace(demo_id="demo_0001")                # a setting
    assert not report(run, other).up_to_date
    assert report(run, other).up_to_date
    (run / C.REPORT_DIR / "summary.md").unlink()            # an output gone
    assert not report(run, other).up_to_date
    monkeypatch.setattr(stage, "code_digest", lambda: "another version of the code")
    assert not report(run, other).up_to_date                # the code
    assert report(run, other).up_to_date

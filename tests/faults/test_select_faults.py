"""select's outputs belong together: replaced whole or not at all, and checked before fitting."""

from __future__ import annotations

import shutil

import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.cli import main


def _select(run, *extra):
    return CliRunner().invoke(main, ["select", str(run), "--no-trends", "--bootstrap", "0",
                                     *extra])


@pytest.fixture
def run_copy(unreported_run, tmp_path):
    return shutil.copytree(unreported_run, tmp_path / "run")


def _snapshot(d):
    return {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.is_file()}


@pytest.mark.fault("a directory at selection/selection.parquet when select writes",
                   "select replaces selection/ whole: the stray directory is gone with the old "
                   "set, never a mix of old and new files")
def test_selection_is_replaced_whole(run_copy):
    assert _select(run_copy).exit_code == 0
    sel = run_copy / C.SELECTION_DIR
    shutil.rmtree(sel / "selection.parquet", ignore_errors=True)
    (sel / "selection.parquet").unlink(missing_ok=True)
    (sel / "selection.parquet").mkdir()
    result = _select(run_copy, "--rho", "0.9")
    assert result.exit_code == 0, result.output
    assert (sel / "selection.parquet").is_file()
    import json
    assert json.loads((sel / "selection.json").read_text())["config"]["rho"] == 0.9


@pytest.mark.fault("the disk fills while select writes its outputs",
                   "one line; the previous selection/ byte-identical (fits, trends, summary and "
                   "choices from one run); no temp directory")
def test_a_failed_write_keeps_the_previous_selection(run_copy, monkeypatch):
    assert _select(run_copy).exit_code == 0
    sel = run_copy / C.SELECTION_DIR
    before = _snapshot(sel)
    from sas_pipe.select import stage

    def full(*_a, **_k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(stage, "write_json_atomic", full)
    result = _select(run_copy, "--rho", "0.9")
    assert result.exit_code == 1
    (line,) = result.stderr.strip().splitlines()
    assert "No space left on device" in line and str(sel) in line
    assert _snapshot(sel) == before
    assert not list(run_copy.glob(".tmp-*"))


@pytest.mark.fault("select where selection/ cannot be created (a file stands at its parent)",
                   "one line before any fitting; nothing written")
def test_an_unwritable_output_is_found_before_fitting(run_copy, tmp_path, monkeypatch):
    from sas_pipe.select import stage

    def must_not_fit(*_a, **_k):
        raise AssertionError("fitted before checking the output")

    monkeypatch.setattr(stage, "reduce_demos", must_not_fit)
    shutil.rmtree(run_copy / C.SELECTION_DIR)
    (run_copy / C.SELECTION_DIR).write_text("a file in the way")
    result = _select(run_copy)
    assert result.exit_code == 1
    (line,) = result.stderr.strip().splitlines()
    assert "a file stands where a directory must be" in line and "selection" in line
    assert (run_copy / C.SELECTION_DIR).read_text() == "a file in the way"


@pytest.mark.parametrize("option, value", [("--ridge", "inf"), ("--ridge", "1e300"),
                                           ("--ridge", "nan"), ("--rho", "0"),
                                           ("--policy-ridge", "-1"), ("--bootstrap", "-3")])
@pytest.mark.fault("a numeric option out of its range (--ridge inf or 1e300, --rho 0, ...)",
                   "one line naming the setting and its range, exit 2, the previous selection "
                   "untouched")
def test_out_of_range_numbers_are_refused(run_copy, option, value):
    assert _select(run_copy).exit_code == 0
    before = _snapshot(run_copy / C.SELECTION_DIR)
    result = _select(run_copy, option, value)
    assert result.exit_code == 2
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith(("error: bad config value", "error: Invalid value"))
    assert _snapshot(run_copy / C.SELECTION_DIR) == before


@pytest.mark.parametrize("args", [["--segments", ","], ["--spaces", " , "], ["--demos", ","],
                                  ["--horizon", "inf"], ["--horizon", "0"]])
@pytest.mark.fault("evaluate with an option that names nothing (`--segments ,`) or an "
                   "unbounded horizon",
                   "one line, exit 2, nothing run (`--segments ,` used to mean all segments)")
def test_evaluate_options_that_name_nothing_are_refused(run_copy, args):
    result = CliRunner().invoke(main, ["evaluate", str(run_copy), *args])
    assert result.exit_code == 2
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("error: ")
    assert not (run_copy / "evaluate").exists()


@pytest.mark.fault("a segment with fewer samples than basis functions (9 for 201)",
                   "select says so in a note line under that segment's choice")
def test_an_underdetermined_fit_is_noted():
    import polars as pl

    from sas_pipe.select.choices import choice_lines

    sel = pl.DataFrame({"segment": ["grasp"], "abstraction": ["Arm"], "selected": [True],
                        "equivalent": [True], "near_tie": [False], "margin": [float("nan")], "score": [1.0],
                        "win_rate": [1.0], "n_samples": [9], "n_basis": [201],
                        "eligible": [True], "criterion": ["heldout"]})
    lines = choice_lines(sel)
    assert lines[1] == ("note: grasp: the fit rests on 9 samples for 201 basis functions; "
                        "record more demonstrations, or use --basis linear")


@pytest.mark.fault("a damaged selection (selection.parquet emptied, selection.json cut short) "
                   "read by evaluate and report",
                   "one line naming the file and `sas-pipe select` again, exit 1, nothing "
                   "written (it was a polars traceback)")
@pytest.mark.parametrize(("name", "content"), [("selection.parquet", b""),
                                              ("selection.json", b"{")])
def test_a_damaged_selection_is_one_line(run_copy, name, content):
    assert _select(run_copy).exit_code == 0
    (run_copy / C.SELECTION_DIR / name).write_bytes(content)
    for command in (["evaluate", str(run_copy), "--heldout", "0"], ["report", str(run_copy)]):
        result = CliRunner().invoke(main, command)
        assert result.exit_code == 1, (command, result.output)
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and name in lines[0] and "sas-pipe select" in lines[0], lines
        assert not (run_copy / "evaluate").exists() and not (run_copy / "report").exists()

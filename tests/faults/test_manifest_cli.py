"""Issue 30: the manifest read by one function (a damaged one refused in one line, never
replaced), RUN_DIR that is a file, SIGTERM, and an unexpected error: one line each, no traceback."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

from sas_pipe import constants as C
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec
from tests.abstractions.conftest import make_run  # noqa: F401  (a fixture, used by name)
from tests.faults._helpers import (
    _bytes,
    _invoke,
    _no_temps,
    _one_line,
    _three_logs,
)


@pytest.mark.fault("issue 30 row 3: manifest.json truncated (`{\"stages\": {`), then info, "
                   "featurize, select",
                   "each says in one line that the manifest is damaged and how to move it "
                   "aside, exit 1; nothing written, the manifest unchanged (it was a "
                   "JSONDecodeError traceback, and the stages replaced it, dropping record's "
                   "entry); after moving it aside the stages run")
def test_a_damaged_manifest_is_refused_not_replaced(make_run):  # noqa: F811
    run = _three_logs(make_run)
    assert _invoke("featurize", run).exit_code == 0
    manifest = run / C.MANIFEST_FILE
    manifest.write_text('{"stages": {')
    tables = _bytes(run / C.FEATURES_DIR)
    for stage in ("info", "featurize", "select"):
        result = _invoke(stage, run)
        assert result.exit_code == 1, (stage, result.output)
        line = _one_line(result)
        assert "manifest.json: is damaged (not JSON" in line and "move it aside" in line, line
        assert manifest.read_text() == '{"stages": {'
    assert _bytes(run / C.FEATURES_DIR) == tables and not (run / C.SELECTION_DIR).exists()
    manifest.rename(run / "manifest.json.damaged")
    assert _invoke("featurize", run).exit_code == 0
    assert "featurize" in json.loads(manifest.read_text())["stages"]


@pytest.mark.fault("issue 30 row 11: RUN_DIR is a file, for every command",
                   "one line naming it (a file, not a directory), exit 2 in every command "
                   "(featurize and select said 2, record 1, info 'no such run directory')")
@pytest.mark.parametrize("command", ["record", "featurize", "select", "segment", "report",
                                     "evaluate", "refine", "run", "info"])
def test_run_dir_that_is_a_file(tmp_path, command):
    path = tmp_path / "run"
    path.write_text("not a run")
    result = _invoke(command, path)
    assert result.exit_code == 2, result.output
    line = _one_line(result)
    assert str(path) in line and "is a file" in line
    assert path.read_text() == "not a run"


_SLOW_FEATURIZE = """
import sys, time
from pathlib import Path
from sas_pipe.featurize import stage
def slow(*a, **k):
    Path(sys.argv[2]).touch()
    time.sleep(60)
stage.run_tasks = slow
from sas_pipe.cli import main
sys.argv = ["sas-pipe", "featurize", sys.argv[1]]
main()
"""


@pytest.mark.fault("SIGTERM while a stage runs",
                   "handled like Ctrl-C: one line (terminated, run again to finish), exit "
                   "143, no temp file, the lock free (it ended with exit 143 and no line)")
def test_sigterm_is_one_line(make_run, tmp_path):  # noqa: F811
    run = make_run(LogSpec(n_steps=4, demo_id="a"))
    marker = tmp_path / "started"
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_FEATURIZE, str(run), str(marker)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not marker.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "terminated (SIGTERM)" in lines[0], err
    assert _no_temps(run)
    assert (run / ".lock").read_text() == ""


@pytest.mark.fault("a bug (an unexpected exception) inside a stage, run from the command line",
                   "one line `error: unexpected error (TypeError: ...)` with how to get the "
                   "traceback, exit 1; no traceback")
def test_an_unexpected_error_is_one_line(make_run, monkeypatch):  # noqa: F811
    from sas_pipe.featurize import stage

    run = make_run(LogSpec(n_steps=4, demo_id="a"))

    def bug(*a, **k):
        raise TypeError("unsupported operand")

    monkeypatch.setattr(stage, "load_library", bug)
    result = _invoke("featurize", run)
    assert result.exit_code == 1
    line = _one_line(result)
    assert "unexpected error (TypeError: unsupported operand)" in line and "SAS_PIPE_DEBUG" in line

"""Issue 30: record on a directory at a log's name, a log with a damaged chunk, a log of
another seed under a seed's name."""

from __future__ import annotations

import shutil

import pytest

from sas_pipe import constants as C
from sas_pipe.batch import BATCH_FAILED_EXIT
from tests.faults._helpers import (
    FAST_RECORD,
    _bytes,
    _flip,
    _invoke,
    _no_temps,
    _one_line,
)


@pytest.mark.fault("issue 30 row 2: a directory at logs/<demo>.mcap and the next demo "
                   "missing, then record",
                   "that demonstration fails in one line, exit 4; the missing one is "
                   "recorded; the directory is left alone (it was an IsADirectoryError "
                   "traceback that stopped the batch)")
def test_record_goes_on_past_a_directory_at_a_log(tmp_path):
    run = tmp_path / "run"
    (run / C.LOGS_DIR / "demo-000003.mcap").mkdir(parents=True)
    result = _invoke("record", run, "--demos", "2", "--seed", "3", *FAST_RECORD)
    assert result.exit_code == BATCH_FAILED_EXIT, result.output
    line = _one_line(result)
    assert "demo-000003.mcap" in line and "a directory stands" in line
    assert (run / C.LOGS_DIR / "demo-000003.mcap").is_dir()
    assert (run / C.LOGS_DIR / "demo-000004.mcap").is_file()
    assert _no_temps(run)


@pytest.mark.fault("issue 30 row 5: 64 bytes flipped in a log's chunk, then record",
                   "record finds the damaged chunk, says 'repaired: ...', and records the log "
                   "again, byte-identical to the original (it said 'already recorded')")
def test_record_repairs_a_log_with_a_damaged_chunk(tmp_path):
    run = tmp_path / "run"
    args = ["--demos", "1", "--seed", "3", *FAST_RECORD]
    assert _invoke("record", run, *args).exit_code == 0
    log = run / C.LOGS_DIR / "demo-000003.mcap"
    good = log.read_bytes()
    _flip(log, len(good) // 3)
    again = _invoke("record", run, *args)
    assert again.exit_code == 0, again.output
    assert "repaired: demo-000003.mcap: it is damaged" in again.stderr
    assert log.read_bytes() == good


@pytest.mark.fault("issue 30 row 8: a log replaced by another seed's recording, then record "
                   "-v",
                   "one line: the log is not the one of that seed (its metadata says seed "
                   "N), move it away; exit 1, nothing recorded or changed (it said 'already "
                   "recorded')")
def test_record_refuses_a_log_of_another_seed(tmp_path):
    run = tmp_path / "run"
    assert _invoke("record", run, "--demos", "2", "--seed", "3", *FAST_RECORD).exit_code == 0
    logs = run / C.LOGS_DIR
    shutil.copy(logs / "demo-000004.mcap", logs / "demo-000003.mcap")
    before = _bytes(logs)
    result = _invoke("record", run, "--demos", "2", "--seed", "3", "-v", *FAST_RECORD)
    assert result.exit_code == 1
    line = _one_line(result)
    assert "demo-000003.mcap: is not the log of seed 3" in line and "seed 4" in line
    assert _bytes(logs) == before

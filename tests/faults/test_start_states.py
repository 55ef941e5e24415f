"""Issue 30: start states checked before PyBullet sees them; a worker that dies fails its
item, not the batch; an OSError in an item fails that item."""

from __future__ import annotations

import shutil
from pathlib import Path

import polars as pl
import pytest

from sas_pipe import constants as C
from sas_pipe.batch import BATCH_FAILED_EXIT
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec
from tests.abstractions.conftest import make_run  # noqa: F401  (a fixture, used by name)
from tests.evaluate.conftest import policy_segment
from tests.evaluate.conftest import run_dir as evaluated_run  # noqa: F401  (a fixture)
from tests.faults._helpers import (
    _attachment_data,
    _flip,
    _invoke,
    _one_line,
    _tables,
)


@pytest.mark.fault("issue 30 row 4: the same damaged start state in a held-out log, then "
                   "evaluate (1 worker)",
                   "that segment's rollouts fail in one line each, naming the attachment, "
                   "exit 4; the other segment's rollouts are kept in evaluation.parquet (it "
                   "was signal 11 and no message)")
def test_evaluate_fails_the_rollouts_of_a_damaged_start_state(evaluated_run, tmp_path):  # noqa: F811
    run = shutil.copytree(evaluated_run, tmp_path / "run")
    shutil.rmtree(run / "evaluate" / "parts", ignore_errors=True)
    (run / "evaluate" / "evaluation.parquet").unlink(missing_ok=True)
    damaged = policy_segment(run)
    other = next(s for s in SC.SEGMENTS if s != damaged)
    log = run / "evaluate" / C.LOGS_DIR / "demo-000001.mcap"
    at, n = _attachment_data(log, f"state/{damaged}.bullet")
    _flip(log, at + n // 2)
    result = _invoke("evaluate", run, "--heldout", "1", "--segments", f"{damaged},{other}",
                     "--horizon", "0.3", "--spaces", "chosen", "--workers", "1")
    assert result.exit_code == BATCH_FAILED_EXIT, result.output
    lines = result.stderr.strip().splitlines()
    assert lines and all(f"demo-000001/{damaged}/" in ln and "fails its CRC check" in ln
                         for ln in lines), result.stderr
    table = pl.read_parquet(run / "evaluate" / "evaluation.parquet")
    assert set(table["segment"].to_list()) == {other}


def test_a_start_state_that_does_not_restore_is_one_line(real_run, monkeypatch):
    from sas_pipe.closedloop import startstate
    from sas_pipe.errors import InputFileError
    from sas_pipe.robot.spangle.episode import Episode

    log = startstate.read_demo_log(real_run / C.LOGS_DIR / "demo-000000.mcap")

    def broken(self, *a, **k):
        raise RuntimeError("Couldn't restore state")

    monkeypatch.setattr(Episode, "restore", broken)
    with pytest.raises(InputFileError, match="does not restore .*record it again"):
        startstate.restore_segment_start(log, "approach")


@pytest.mark.fault("a worker process that dies (signal 11) while running one item, 2 workers",
                   "that item fails in one line (its worker died), the others' results are "
                   "kept (it was a BrokenProcessPool traceback losing them all)")
def test_a_worker_that_dies_fails_its_item_only():
    from sas_pipe.engine import WORKER_DIED, EngineConfig, run_tasks
    from tests._engine_tasks import segfaults_on_three

    outcomes = run_tasks(segfaults_on_three, list(range(6)),
                         EngineConfig(workers=2, progress=False))
    assert [o.result for o in outcomes if o.ok] == [0, 1, 2, 4, 5]
    assert [o.error for o in outcomes if not o.ok] == [WORKER_DIED]


@pytest.mark.fault("an OSError inside one item of a batch (EACCES, EISDIR, ... on its input)",
                   "that item fails in one line naming the path and the OS's reason, exit 4; "
                   "the other items go on")
def test_an_os_error_in_an_item_fails_that_item(make_run, monkeypatch):  # noqa: F811
    from sas_pipe.featurize import stage

    run = make_run(LogSpec(n_steps=4, demo_id="a"), LogSpec(n_steps=4, demo_id="b"))
    real = stage.featurize_log

    def eacces_on_b(log, *a, **k):
        if Path(log).name == "b.mcap":
            raise PermissionError(13, "Permission denied", str(log))
        return real(log, *a, **k)

    monkeypatch.setattr(stage, "featurize_log", eacces_on_b)
    result = _invoke("featurize", run)
    assert result.exit_code == BATCH_FAILED_EXIT
    line = _one_line(result)
    assert "b.mcap" in line and "Permission denied" in line
    assert _tables(run) == ["a.parquet"]

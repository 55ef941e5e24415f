"""Staleness is decided on content digests, never on names, sizes or times: a touched input is
current, an input with other bytes of the same size is stale."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.cli import main
from sas_pipe.data_files import data_path
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec, write_log


def _invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def _touch(path: Path, seconds: float = 100.0) -> None:
    st = path.stat()
    later = st.st_mtime_ns + int(seconds * 1e9)
    os.utime(path, ns=(later, later))


@pytest.mark.fault("featurize after a log is touched, then replaced by another log of the same "
                   "size, then restored",
                   "touched: up to date, nothing written; same size, other bytes: its table "
                   "written again; restored: written again, byte-identical to the first")
def test_featurize_up_to_date_is_the_log_digest(tmp_path):
    run = tmp_path / "run"
    (run / "logs").mkdir(parents=True)
    for d in "ab":
        write_log(run / "logs" / f"{d}.mcap", LogSpec(n_steps=4, demo_id=d))
    a, b = run / "logs" / "a.mcap", run / "logs" / "b.mcap"
    assert a.stat().st_size == b.stat().st_size   # the premise: same size, other bytes
    assert "2 table(s) written" in _invoke("featurize", run).stdout
    first = (run / "features" / "a.parquet").read_bytes()

    _touch(a)
    assert "0 table(s) written, 2 up to date" in _invoke("featurize", run).stdout

    original = a.read_bytes()
    # other bytes of the same size (not b's: a copy of b would be the same log twice, one
    # demonstration, left out in a line)
    write_log(a, LogSpec(n_steps=4, demo_id="c"))
    assert a.stat().st_size == len(original) and a.read_bytes() != original
    assert "1 table(s) written, 1 up to date" in _invoke("featurize", run).stdout
    assert (run / "features" / "a.parquet").read_bytes() != first

    a.write_bytes(original)
    assert "1 table(s) written, 1 up to date" in _invoke("featurize", run).stdout
    assert (run / "features" / "a.parquet").read_bytes() == first


@pytest.fixture
def selected_copy(unreported_run, tmp_path):
    run = shutil.copytree(unreported_run, tmp_path / "run")
    library = tmp_path / "library.toml"
    shutil.copy(data_path("abstractions.toml"), library)
    done = _invoke("select", run, "--no-trends", "--bootstrap", "0", "--abstractions", library)
    assert done.exit_code == 0, done.output
    return run, library


@pytest.mark.fault("report after a feature table is touched, after one byte of it is changed "
                   "(same size), and after the abstraction library is edited",
                   "touched: the report is made; changed: one line, the selection is out of "
                   "date (1 changed since), run select; library edited: the same, naming the "
                   "library")
def test_report_compares_input_digests(selected_copy):
    run, library = selected_copy
    table = min((run / C.FEATURES_DIR).glob("*.parquet"))
    _touch(table)
    made = _invoke("report", run, "--no-figures")
    assert made.exit_code == 0, made.output

    good = table.read_bytes()
    data = bytearray(good)
    data[len(data) // 2] ^= 0xFF
    table.write_bytes(bytes(data))
    refused = _invoke("report", run, "--no-figures")
    assert refused.exit_code == 1
    (line,) = refused.stderr.strip().splitlines()
    assert f"the selection is out of date (1 changed since (first {table.name}))" in line

    table.write_bytes(good)
    library.write_text(library.read_text() + "\n# edited after select\n")
    refused = _invoke("report", run, "--no-figures")
    assert refused.exit_code == 1
    assert "the abstraction library changed since" in refused.stderr


@pytest.mark.fault("evaluate's stored-rollout key after its log is touched, and after the log "
                   "is replaced by one of the same size; which code the key hashes",
                   "touched: the same key (reused); other bytes of the same size: another key "
                   "(run again); the code hashed includes record's world, robot, "
                   "demonstrator, task and sensors (it was evaluate/*.py only)")
def test_rollout_key_is_the_log_digest_and_the_code_it_runs(tmp_path):
    from sas_pipe.evaluate import tasks as stage

    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    write_log(a, LogSpec(n_steps=4, demo_id="a"))
    write_log(b, LogSpec(n_steps=4, demo_id="b"))
    task = stage.Task(str(a), True, "grasp", "replay", 0, None, 1.5, None, str(tmp_path))
    key = stage.task_key(task)
    _touch(a)
    assert stage.task_key(task) == key
    a.write_bytes(b.read_bytes())
    assert stage.task_key(task) != key

    here = Path(stage.__file__).parent
    closure = {str(p.relative_to(here.parent)) for p in stage.rollout_sources()}
    for module in ("robot/spangle/world.py", "robot/spangle/robot.py", "robot/spangle/demonstrator.py",
                   "robot/spangle/task.py", "robot/spangle/sensors.py", "model/basis.py",
                   "programs/sensors/blob.py"):
        assert module in closure, module
    assert "evaluate/stage.py" not in closure and "select/stage.py" not in closure

"""`sas-pipe featurize RUN --logs PATH...`: bare files, bag directories and folders of them,
besides RUN/logs/; ids from the logs' names; two logs with one id refused in one line."""

from __future__ import annotations

import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.cli import main
from sas_pipe.errors import InputFileError
from sas_pipe.logs import collect
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec, write_log
from tests.logs.bags import rewrite_as_bag


def invoke(*args):
    result = CliRunner().invoke(main, ["featurize", *map(str, args)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exc_info
    return result


@pytest.fixture
def logs(tmp_path):
    """elsewhere/a.mcap, elsewhere/bags/b (mcap bag, split in 2), elsewhere/bags/c (sqlite3)."""
    root = tmp_path / "elsewhere"
    a = write_log(root / "a.mcap", LogSpec(n_steps=6, demo_id="a"))
    src = write_log(tmp_path / "src" / "x.mcap", LogSpec(n_steps=6, demo_id="x"))
    b = rewrite_as_bag(src, root / "bags" / "b", "mcap", parts=2)
    c = rewrite_as_bag(src, root / "bags" / "c", "sqlite3")
    return a, b, c


def test_files_bags_and_folders_without_a_logs_dir(tmp_path, logs):
    a, b, _ = logs
    run = tmp_path / "run"
    result = invoke(run, "--logs", a, "--logs", b.parent, "--workers", "1")
    assert result.exit_code == 0, result.output
    assert "3 table(s) written" in result.stdout
    tables = {p.stem: pl.read_parquet(p) for p in (run / "features").glob("*.parquet")}
    assert set(tables) == {"a", "b", "c"}
    assert tables["b"]["demo_id"].unique().to_list() == ["b"]
    assert tables["b"].drop("demo_id").equals(tables["c"].drop("demo_id"))
    assert tables["b"].height == 6  # the split bag is one demonstration


def test_logs_dir_holds_bags_too_and_paths_after_logs(tmp_path, logs):
    a, b, c = logs
    run = tmp_path / "run"
    (run / "logs").mkdir(parents=True)
    b.rename(run / "logs" / "b")
    result = invoke(run, "--logs", a, c, "--workers", "1")
    assert result.exit_code == 0, result.output
    assert sorted(p.stem for p in (run / "features").glob("*.parquet")) == ["a", "b", "c"]


def test_two_logs_with_one_id_are_refused_in_one_line(tmp_path, logs):
    _, b, _ = logs
    other = write_log(tmp_path / "other" / "b.mcap", LogSpec(n_steps=4, demo_id="b"))
    run = tmp_path / "run"
    result = invoke(run, "--logs", b, other)
    assert result.exit_code != 0
    lines = [x for x in result.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert str(other) in lines[0] and str(b) in lines[0] and "'b'" in lines[0]
    assert not run.exists()  # nothing written


@pytest.mark.parametrize("make,needle", [
    (lambda d: d / "missing.mcap", "no such file"),
    (lambda d: (d / "notes.txt").write_text("x") and d / "notes.txt", "not a log"),
    (lambda d: (d / "empty").mkdir() or d / "empty", "no logs here"),
])
def test_bad_paths_are_one_line_errors(tmp_path, make, needle):
    path = make(tmp_path)
    result = invoke(tmp_path / "run", "--logs", path)
    assert result.exit_code != 0
    lines = [x for x in result.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and needle in lines[0] and str(path) in lines[0]


def test_the_same_log_twice_counts_once(logs):
    a, b, _ = logs
    assert [s.demo_id for s in collect([a, a, b, b.parent])] == ["a", "b", "c"]
    # a folder given with one of its own logs again: still once each
    assert [s.demo_id for s in collect([a.parent, a])] == ["a"]
    with pytest.raises(InputFileError, match="'a' is also the id of"):
        collect([a, write_log(a.parent / "x" / "a.mcap", LogSpec(n_steps=2))])


def test_no_logs_at_all(tmp_path):
    result = invoke(tmp_path / "run")
    assert result.exit_code != 0 and "no logs/ directory" in result.stderr


def test_a_chunk_with_a_bad_crc_fails_the_log_in_one_line(tmp_path):
    """rosbags checks every chunk's CRC as it reads: a wrong CRC (data intact) is reported."""
    import struct

    from mcap.reader import make_reader

    run = tmp_path / "run"
    log = write_log(run / "logs" / "a.mcap", LogSpec(n_steps=6, demo_id="a"))
    with log.open("rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[0]
    data = bytearray(log.read_bytes())
    at = chunk.chunk_start_offset + 9 + 24  # opcode, length, start, end, size, then the CRC
    (crc,) = struct.unpack_from("<I", data, at)
    struct.pack_into("<I", data, at, crc ^ 1)
    log.write_bytes(bytes(data))
    result = invoke(run, "--workers", "1")
    assert result.exit_code != 0
    assert "a.mcap: the chunk of t=0.00-0.25 s fails its CRC check" in result.stderr
    assert not (run / "features" / "a.parquet").exists()

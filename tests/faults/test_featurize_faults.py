"""featurize on damaged input: one line per log, the others processed, nothing stale kept."""

from __future__ import annotations

import subprocess
import sys

import cv2
import numpy as np
import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.batch import BATCH_FAILED_EXIT
from sas_pipe.cli import main
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec
from tests.abstractions.conftest import make_run  # noqa: F401  (a fixture, used by name)


def _featurize(run, *extra):
    return CliRunner().invoke(main, ["featurize", str(run), *extra])


def _tables(run):
    return sorted(p.name for p in (run / "features").glob("*.parquet"))


@pytest.mark.fault("a channel the programs read is in the log with no message on it",
                   "the programs that read it are left out of that log's table, in one warning "
                   "naming the channel and the abstractions that need them; the rest computed")
def test_a_channel_without_messages_leaves_its_programs_out(make_run):  # noqa: F811
    run = make_run(LogSpec(n_steps=4, demo_id="quiet", empty=(SC.TOPIC_SONAR,)),
                   LogSpec(n_steps=4, demo_id="good"))
    result = _featurize(run)
    assert result.exit_code == 0, result.output
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("warning: 1 table(s) (quiet) lack the inputs of 2 program(s), "
                           f"left out: sonar_hole, sonar_object (sonar: no messages on "
                           f"{SC.TOPIC_SONAR})")
    assert _tables(run) == ["good.parquet", "quiet.parquet"]
    quiet = pl.read_parquet(run / "features" / "quiet.parquet")
    good = pl.read_parquet(run / "features" / "good.parquet")
    assert set(good.columns) - set(quiet.columns) == {c for c in good.columns if "sonar" in c}


@pytest.mark.fault("a log featurized once, then damaged, then featurized again",
                   "the log fails in one line and its old table is removed, so select cannot "
                   "use it unawares")
def test_a_failed_refeaturize_removes_the_stale_table(make_run):  # noqa: F811
    run = make_run(LogSpec(n_steps=4, demo_id="a"), LogSpec(n_steps=4, demo_id="b"))
    assert _featurize(run).exit_code == 0
    log = run / "logs" / "a.mcap"
    log.write_bytes(log.read_bytes()[: log.stat().st_size // 2])
    result = _featurize(run)
    assert result.exit_code == BATCH_FAILED_EXIT
    assert "its old table a.parquet was removed" in result.stderr
    assert _tables(run) == ["b.parquet"]


@pytest.mark.fault("a PNG frame with a damaged chunk (64 bytes overwritten in its IDAT)",
                   "exactly one line on the process's real stderr (libpng's own complaint "
                   "is pre-empted by a chunk CRC check)")
def test_a_damaged_png_gives_one_line_on_the_real_stderr(tmp_path):
    rng = np.random.default_rng(0)
    png = bytearray(cv2.imencode(".png", (rng.random((60, 80, 3)) * 255).astype(np.uint8))[1])
    png[len(png) // 2:len(png) // 2 + 64] = b"\xff" * 64
    (tmp_path / "bad.png").write_bytes(bytes(png))
    code = ("import sys\nfrom sas_pipe.programs.blob_detect import decode_bgr\n"
            "try:\n    decode_bgr(open(sys.argv[1], 'rb').read())\n"
            "except Exception as exc:\n    print(f'error: {exc}', file=sys.stderr)\n")
    done = subprocess.run([sys.executable, "-c", code, str(tmp_path / "bad.png")],
                          capture_output=True, text=True, check=False)
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "fails its CRC" in lines[0], done.stderr


@pytest.mark.fault("the disk fills while one log's table is written",
                   "one line naming the table and the OS error; the other logs' tables are "
                   "written and the manifest updated")
def test_a_failed_table_write_is_one_line_and_the_batch_goes_on(make_run, monkeypatch):  # noqa: F811
    from sas_pipe.featurize import stage

    run = make_run(LogSpec(n_steps=4, demo_id="a"), LogSpec(n_steps=4, demo_id="b"))
    real = stage.write_table

    def fills_on_a(frame, path, *args, **kwargs):
        if ".tmp-a.parquet" in str(path):
            raise OSError(28, "No space left on device")
        return real(frame, path, *args, **kwargs)

    monkeypatch.setattr(stage, "write_table", fills_on_a)
    result = _featurize(run, "--workers", "1")
    assert result.exit_code == BATCH_FAILED_EXIT
    (line,) = result.stderr.strip().splitlines()
    assert "a.parquet: No space left on device" in line and "Traceback" not in result.output
    assert _tables(run) == ["b.parquet"]
    assert not list((run / "features").glob(".tmp-*"))
    import json
    assert list(json.loads((run / "manifest.json").read_text())["stages"]["featurize"][
        "failed"]) == ["a.mcap"]


@pytest.mark.fault("a feature column dropped from every table after featurize "
                   "(m.navigation.turn)",
                   "select names the column in one line per table, instead of fitting smaller "
                   "spaces; no table left to use, so nothing is written (exit 4)")
def test_a_dropped_column_is_named_not_silently_skipped(make_run):  # noqa: F811
    import polars as pl

    run = make_run(LogSpec(n_steps=12, demo_id="a"), LogSpec(n_steps=12, demo_id="b"))
    assert _featurize(run).exit_code == 0
    for table in (run / "features").glob("*.parquet"):
        meta = pl.read_parquet_metadata(table)
        meta.pop("ARROW:schema", None)
        pl.read_parquet(table).drop("m.navigation.turn").write_parquet(table, metadata=meta)
    result = CliRunner().invoke(main, ["select", str(run), "--no-trends"])
    assert result.exit_code == BATCH_FAILED_EXIT
    lines = result.stderr.strip().splitlines()
    assert [line.split(": ")[1].rsplit("/", 1)[-1] for line in lines] == ["a.parquet",
                                                                           "b.parquet"]
    assert all("declares 1 column(s) it does not have (m.navigation.turn)" in line
               for line in lines)
    assert not (run / "selection").exists()


@pytest.mark.fault("64 bytes overwritten in the middle of a recorded log",
                   "featurize fails that log in one line naming the damaged chunk's time "
                   "range (before: exit 0 and a wrist velocity of 906743 rad/s in the table)")
def test_flipped_bytes_name_the_damaged_chunk(real_run):
    log = min((real_run / "logs").glob("*.mcap"))
    data = bytearray(log.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = b"\xff" * 64
    log.write_bytes(bytes(data))
    result = _featurize(real_run, "--workers", "1")
    assert result.exit_code == BATCH_FAILED_EXIT
    (line,) = result.stderr.strip().splitlines()
    assert f"{log.name}: the chunk of t=" in line and "fails its CRC check" in line
    assert not (real_run / "features" / f"{log.stem}.parquet").exists()

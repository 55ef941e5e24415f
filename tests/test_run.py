"""The pipeline end to end: `sas-pipe run`, engine parity, resume after a kill, and a choice
that follows the data (issue 6)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.artifacts.selection import load_selection, load_trends
from sas_pipe.cli import main
from sas_pipe.engine import EngineConfig
from sas_pipe.featurize.stage import featurize
from sas_pipe.model.config import SelectConfig
from sas_pipe.programs.library import load_library
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.select.stage import select
from tests.conftest import RECORDED_SEEDS

SELECTION_KEYS = ["segment", "abstraction"]


def stage_outputs(run: Path) -> dict[str, pl.DataFrame]:
    """Everything featurize and select wrote, as frames in a fixed row order."""
    out = {f"features/{p.name}": pl.read_parquet(p)
           for p in sorted((run / C.FEATURES_DIR).glob("*.parquet"))}
    out["selection"] = load_selection(run).sort(SELECTION_KEYS)
    out["trends"] = load_trends(run).sort(["segment", "abstraction", "step"])
    return out


def assert_same(a: dict[str, pl.DataFrame], b: dict[str, pl.DataFrame], rel: float) -> None:
    assert a.keys() == b.keys()
    for name, x in a.items():
        y = b[name]
        assert x.columns == y.columns and x.height == y.height, name
        for col in x.columns:
            if x[col].dtype.is_float():
                xs, ys = x[col].to_numpy(), y[col].to_numpy()
                assert np.array_equal(np.isnan(xs), np.isnan(ys)), f"{name}:{col}"
                ok = ~np.isnan(xs)
                np.testing.assert_allclose(xs[ok], ys[ok], rtol=rel, atol=0,
                                           err_msg=f"{name}:{col}")
            else:
                assert x[col].to_list() == y[col].to_list(), f"{name}:{col}"


@pytest.fixture(scope="module")
def reference(recorded_logs, tmp_path_factory) -> tuple[Path, dict[str, pl.DataFrame]]:
    """featurize + select on the recorded logs, uninterrupted, one worker."""
    run = tmp_path_factory.mktemp("reference")
    shutil.copytree(recorded_logs, run / C.LOGS_DIR)
    featurize(run, None, EngineConfig(progress=False))
    select(run, None, EngineConfig(progress=False))
    return run, stage_outputs(run)


@pytest.mark.parametrize("engine", [
    EngineConfig(workers=2, progress=False),
    pytest.param(EngineConfig(workers=2, engine="ray", progress=False), marks=pytest.mark.slow),
], ids=["local-2", "ray-2"])
def test_every_engine_gives_the_one_worker_results(reference, real_run, engine):
    if engine.engine == "ray":
        ray = pytest.importorskip("ray")
    try:
        featurize(real_run, None, engine)
        select(real_run, None, engine)
    finally:
        if engine.engine == "ray":
            ray.shutdown()
    assert_same(reference[1], stage_outputs(real_run), rel=1e-12)


def _sas_pipe(*args: str) -> list[str]:
    return [sys.executable, "-c", "from sas_pipe.cli import main; main()", *args]


def _wait_for(proc: subprocess.Popen, directory: Path, pattern: str, limit_s: float = 120) -> None:
    """Poll until a file matching `pattern` appears in `directory` or `proc` ends."""
    deadline = time.monotonic() + limit_s
    while proc.poll() is None and time.monotonic() < deadline:
        if directory.is_dir() and any(directory.glob(pattern)):
            return
        time.sleep(0.005)


def test_a_killed_run_resumes_to_the_same_results(reference, real_run):
    """SIGKILL `sas-pipe run` part-way (after its first feature table), run it again: it
    finishes what is missing and the outputs equal an uninterrupted run's."""
    demos = ["--demos", str(len(RECORDED_SEEDS)), "--seed", str(RECORDED_SEEDS[0])]
    proc = subprocess.Popen(_sas_pipe("run", str(real_run), *demos),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(proc, real_run / C.FEATURES_DIR, "*.parquet")
    assert proc.poll() is None, "the run ended before it could be interrupted"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (real_run / C.SELECTION_DIR / "selection.parquet").exists()

    result = CliRunner().invoke(main, ["run", str(real_run), *demos])
    assert result.exit_code == 0, result.output
    assert f"{len(RECORDED_SEEDS)} already recorded" in result.output
    assert_same(reference[1], stage_outputs(real_run), rel=0)
    for segment in SC.SEGMENTS:
        assert any(line.startswith(f"{segment}: ") for line in result.output.splitlines())
    assert str(real_run / C.REPORT_DIR / "report.rrd") in result.output
    assert not list(real_run.rglob(".tmp-*")), "a temp file survived the resume"


def test_ctrl_c_says_how_to_resume(real_run):
    proc = subprocess.Popen(_sas_pipe("featurize", str(real_run)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    features = real_run / C.FEATURES_DIR
    # Interrupt while the first table is being written (its temp file exists).
    _wait_for(proc, features, ".tmp-*")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.fail("featurize finished before the interrupt; the test needs a longer batch")
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1].startswith("error: interrupted; run the same command")
    assert "Traceback" not in err
    assert not list(features.glob(".tmp-*")), "the interrupted table's temp file survived"


def _e_value(selection: pl.DataFrame, segment: str, abstraction: str) -> float:
    row = selection.filter((pl.col("segment") == segment) & (pl.col("abstraction") == abstraction))
    return row["e_value"].item()


def _ranked(selection: pl.DataFrame, segment: str) -> list[str]:
    rows = selection.filter((pl.col("segment") == segment) & pl.col("eligible"))
    return rows.sort("rank")["abstraction"].to_list()


def test_removing_the_winner_makes_the_best_of_the_rest_win(reference, tmp_path):
    run, _ = reference
    before = load_selection(run)
    winners = {seg: _ranked(before, seg)[0] for seg in SC.SEGMENTS if _ranked(before, seg)}
    lib = load_library()
    text = []
    for a in lib.without(winners.values()).abstractions:
        sensors = ", ".join(f'"{s}"' for s in a.sensors)
        text.append(f'[[abstraction]]\nname = "{a.name}"\nsensors = [{sensors}]\n'
                    f'motor = "{a.motor}"\n')
    path = tmp_path / "without_winners.toml"
    path.write_text("\n".join(text))
    out = tmp_path / "out"
    shutil.copytree(run / C.FEATURES_DIR, out / C.FEATURES_DIR)
    after = select(out, SelectConfig(abstractions=path, trends=False)).selection
    runner_up_won = 0
    for seg in winners:
        rest = [a for a in _ranked(before, seg) if a not in winners.values()]
        # the ranking (rank 1: the best score), not the compact choice within the set
        chosen = after.filter((pl.col("segment") == seg) & (pl.col("rank") == 1))
        assert chosen["abstraction"].to_list() == rest[:1], seg
        runner_up_won += rest[:1] == _ranked(before, seg)[1:2]
    assert runner_up_won >= 1


def test_shuffling_a_segments_states_changes_the_choice_or_raises_its_error(reference, tmp_path):
    """Permute the state among a segment's rows: the sensor values and the motor levels in
    force (m, part of the state, DESIGN.md), while the actions a, rewards and order stay. The
    state no longer tells the return, so the winner's error must rise or the winner go."""
    run, _ = reference
    before = load_selection(run)
    out = tmp_path / "shuffled"
    (out / C.FEATURES_DIR).mkdir(parents=True)
    rng = np.random.default_rng(7)
    for src in sorted((run / C.FEATURES_DIR).glob("*.parquet")):
        df = pl.read_parquet(src)
        sensors = [c for c in df.columns if c.startswith((C.SENSOR_PREFIX, C.MOTOR_PREFIX))]
        parts = []
        for seg in df["segment"].unique(maintain_order=True):
            part = df.filter(pl.col("segment") == seg)
            perm = rng.permutation(part.height)
            parts.append(part.with_columns([part[c].gather(perm) for c in sensors]))
        meta = {k: v for k, v in pl.read_parquet_metadata(src).items() if k != "ARROW:schema"}
        pl.concat(parts).write_parquet(out / C.FEATURES_DIR / src.name, metadata=meta)
    after = select(out, SelectConfig(trends=False)).selection
    for seg in SC.SEGMENTS:
        ranked = _ranked(before, seg)
        if not ranked:
            continue
        winner = ranked[0]
        new_winner = _ranked(after, seg)[0]
        assert (new_winner != winner
                or _e_value(after, seg, winner) > _e_value(before, seg, winner)), seg

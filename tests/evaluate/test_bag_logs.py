"""`sas-pipe evaluate --logs BAG`: a held-out demonstration given as a rosbag2 directory (its
storage file the recorded .mcap, as `ros2 bag reindex` leaves it) evaluates exactly as the bare
.mcap in RUN/evaluate/logs does."""

from __future__ import annotations

import shutil

import polars as pl
from click.testing import CliRunner

from sas_pipe.cli import main
from sas_pipe.evaluate.stage import EVALUATE_DIR, EVALUATION_FILE
from tests.logs.bags import reindexed_bag

from .conftest import HELDOUT, policy_segment


def _copy_run(run_dir, dest):
    """The tiny run without its evaluate/ folder (other tests write there)."""
    shutil.copytree(run_dir, dest, ignore=shutil.ignore_patterns(EVALUATE_DIR))
    return dest


def _evaluate(run, *extra):
    segment = policy_segment(run)
    result = CliRunner().invoke(main, ["evaluate", str(run), "--heldout", "0", "--segments",
                                       segment, "--spaces", "chosen", "--no-replay",
                                       "--horizon", "0.6", *extra])
    assert result.exit_code == 0, result.output
    return pl.read_parquet(run / EVALUATE_DIR / EVALUATION_FILE).drop("wall_s")


def test_a_held_out_bag_given_with_logs_evaluates_as_its_mcap(run_dir, tmp_path):
    as_mcap = _copy_run(run_dir, tmp_path / "mcap")
    (as_mcap / EVALUATE_DIR / "logs").mkdir(parents=True)
    shutil.copy(run_dir / EVALUATE_DIR / "logs" / f"{HELDOUT}.mcap",
                as_mcap / EVALUATE_DIR / "logs")
    want = _evaluate(as_mcap)

    as_bag = _copy_run(run_dir, tmp_path / "bag")
    bag = reindexed_bag(run_dir / EVALUATE_DIR / "logs" / f"{HELDOUT}.mcap",
                        tmp_path / "bags" / HELDOUT)
    got = _evaluate(as_bag, "--logs", str(bag.parent))
    assert got.height == want.height == 1
    assert got["demo_id"].to_list() == [HELDOUT] and got["heldout"].all()
    assert got.equals(want)


def test_a_missing_logs_path_is_one_line(run_dir, tmp_path):
    run = _copy_run(run_dir, tmp_path / "run")
    missing = tmp_path / "nowhere"
    result = CliRunner().invoke(main, ["evaluate", str(run), "--heldout", "0", "--logs",
                                       str(missing)])
    lines = result.output.strip().splitlines()
    assert result.exit_code != 0 and len(lines) == 1, result.output
    assert lines[0].startswith("error:") and str(missing) in lines[0], lines
    assert not (run / EVALUATE_DIR / EVALUATION_FILE).exists()

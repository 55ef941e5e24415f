"""`sas-pipe evaluate` end to end on the tiny run, and its one-line errors."""

from __future__ import annotations

import json
import shutil

import polars as pl
from click.testing import CliRunner

from sas_pipe.artifacts.evaluation import (
    EVALUATE_DIR,
    EVALUATION_FILE,
    PATHS_FILE,
    SCHEMA,
    load_evaluation,
)
from sas_pipe.cli import main

from .conftest import DEMO, HELDOUT, policy_segment


def _fails_with_one_line(result, needle: str) -> None:
    assert result.exit_code != 0
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    assert needle in lines[0], lines[0]
    assert "Traceback" not in result.output


def test_evaluate_writes_the_table_and_prints_success_per_segment(run_dir):
    segment = policy_segment(run_dir)
    result = CliRunner().invoke(main, ["evaluate", str(run_dir), "--heldout", "1",
                                       "--segments", segment, "--horizon", "0.6"])
    assert result.exit_code == 0, result.output
    table = pl.read_parquet(run_dir / EVALUATE_DIR / EVALUATION_FILE)
    assert dict(table.schema) == SCHEMA
    sel = pl.read_parquet(run_dir / "selection" / "selection.parquet").filter(
        (pl.col("segment") == segment) & pl.col("eligible"))
    policies = table.filter(pl.col("role") != "replay")
    assert policies["role"].to_list() == ["chosen", "runner_up", "worst"][:min(3, sel.height)]
    replay = table.filter(pl.col("role") == "replay").row(0, named=True)
    # the demonstration's own commands from its restored start reach the goal, in the
    # demonstrated number of steps or fewer
    assert replay["success"] and replay["steps"] <= replay["demo_steps"]
    assert replay["end_dist_wrist_m"] < 0.02
    chosen = sel.filter(pl.col("selected"))["abstraction"][0]
    assert table.filter(pl.col("role") == "chosen")["abstraction"][0] == chosen
    assert table["demo_id"].to_list() == [HELDOUT] * table.height   # nothing recorded
    assert table["heldout"].all()
    assert (policies["max_steps"] == int(-(-0.6 * table["demo_steps"][0] // 1))).all()
    assert replay["max_steps"] == replay["demo_steps"]
    assert (table["steps"] <= table["max_steps"]).all()
    assert policies["action_dist"].is_not_nan().all()
    # the share of steps off the fits' support, NaN for the replay (it runs no fit)
    assert policies["off_support_frac"].is_between(0.0, 1.0).all()
    assert table.filter(pl.col("role") == "replay")["off_support_frac"].is_nan().all()
    paths = pl.read_parquet(run_dir / EVALUATE_DIR / PATHS_FILE)
    for row in table.iter_rows(named=True):   # the start state, then one state per step run
        mine = paths.filter(pl.col("abstraction") == row["abstraction"])
        assert mine["step"].to_list() == list(range(mine.height))
        assert mine.height in (row["steps"], row["steps"] + 1)
    loaded = load_evaluation(run_dir)
    assert loaded.table.equals(table)
    md = loaded.markdown()
    assert f"| {segment} | {chosen}: " in md and md.startswith("## Fitted policies")
    out = result.output.splitlines()
    assert out[0].startswith(f"evaluate: {table.height} rollouts from 1 held-out")
    assert out[2].startswith(segment) and chosen in out[2]


def test_unknown_segment_is_one_line(run_dir):
    r = CliRunner().invoke(main, ["evaluate", str(run_dir), "--segments", "dance"])
    _fails_with_one_line(r, "unknown segment 'dance'; known: approach")


def test_unknown_demonstration_is_one_line(run_dir):
    r = CliRunner().invoke(main, ["evaluate", str(run_dir), "--demos", "demo-999999"])
    _fails_with_one_line(r, f"unknown demonstration 'demo-999999'; known: {DEMO}, {HELDOUT}")


def test_run_without_selection_is_one_line_and_writes_nothing(run_dir, tmp_path):
    bare = tmp_path / "bare"
    shutil.copytree(run_dir / "logs", bare / "logs")
    r = CliRunner().invoke(main, ["evaluate", str(bare), "--demos", DEMO])
    _fails_with_one_line(r, "no selection/selection.parquet; run `sas-pipe select RUN_DIR`")
    assert not (bare / EVALUATE_DIR).exists()


def test_bad_option_values_are_one_line(run_dir):
    r = CliRunner().invoke(main, ["evaluate", str(run_dir), "--heldout", "-2"])
    _fails_with_one_line(r, "heldout_demos")
    r = CliRunner().invoke(main, ["evaluate", str(run_dir / "nope")])
    _fails_with_one_line(r, "is not a directory")


def test_a_rerun_reuses_complete_rollouts_and_redoes_stale_ones(run_dir):
    args = ["evaluate", str(run_dir), "--heldout", "1", "--segments", "traverse",
            "--horizon", "0.3"]
    assert CliRunner().invoke(main, args).exit_code == 0
    first = pl.read_parquet(run_dir / EVALUATE_DIR / EVALUATION_FILE)
    parts = sorted((run_dir / EVALUATE_DIR / "parts" / HELDOUT).glob("traverse__*.json"))
    assert len(parts) == first.height
    stale = json.loads(parts[0].read_text())
    stale["key"] = "from an older fit"
    parts[0].write_text(json.dumps(stale))
    assert CliRunner().invoke(main, args).exit_code == 0
    second = pl.read_parquet(run_dir / EVALUATE_DIR / EVALUATION_FILE)
    redone = parts[0].name.removeprefix("traverse__").removesuffix(".json")
    same = second["abstraction"] != redone
    # reused rows are the stored ones, wall time included; the stale one ran again
    assert second.filter(same).equals(first.filter(first["abstraction"] != redone))
    assert (second.filter(~same)["wall_s"] != first.filter(first["abstraction"] == redone)
            ["wall_s"]).all()
    assert json.loads(parts[0].read_text())["key"] != "from an older fit"


def test_summary_section_is_empty_without_an_evaluation_and_the_table_with_one(run_dir,
                                                                               tmp_path):
    from sas_pipe.artifacts.evaluation import summary_section

    assert summary_section(tmp_path) == ""
    CliRunner().invoke(main, ["evaluate", str(run_dir), "--heldout", "1", "--segments",
                              "traverse", "--horizon", "0.3"])
    section = summary_section(run_dir)
    assert section.startswith("\n## Fitted policies in the simulator")
    assert "| traverse | " in section and "demonstration replayed" in section


def test_spaces_all_runs_every_eligible_space_and_correlates_the_criteria(run_dir):
    args = ["evaluate", str(run_dir), "--heldout", "1", "--segments", "traverse",
            "--horizon", "0.3", "--spaces", "all", "--no-replay"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    table = pl.read_parquet(run_dir / EVALUATE_DIR / EVALUATION_FILE)
    sel = pl.read_parquet(run_dir / "selection" / "selection.parquet").filter(
        (pl.col("segment") == "traverse") & pl.col("eligible")).sort("rank")
    assert table["abstraction"].sort().to_list() == sel["abstraction"].sort().to_list()
    roles = dict(zip(table["abstraction"], table["role"]))
    assert roles[sel["abstraction"][0]] == "chosen" and roles[sel["abstraction"][-1]] == "worst"
    assert set(roles.values()) <= {"chosen", "runner_up", "worst", "other"}
    corr = pl.read_parquet(run_dir / EVALUATE_DIR / "criteria.parquet")
    assert set(corr["criterion"]) >= {"heldout", "paper", "bic"}
    assert (corr["n_spaces"] == sel.height).all()
    md = load_evaluation(run_dir).markdown()
    assert "median eligible" in md and "Spearman rank correlation" in md
    # the chosen one again: reused from the stored rollouts of the run above
    again = CliRunner().invoke(main, [*args[:-3], "--spaces", "chosen", "--no-replay"])
    assert again.exit_code == 0, again.output
    one = pl.read_parquet(run_dir / EVALUATE_DIR / EVALUATION_FILE)
    first = table.filter(pl.col("role") == "chosen")
    assert one["wall_s"].to_list() == first["wall_s"].to_list()


def test_unknown_space_is_one_line(run_dir):
    r = CliRunner().invoke(main, ["evaluate", str(run_dir), "--spaces", "chosen,Nowhere"])
    _fails_with_one_line(r, "unknown space 'Nowhere'")


def test_a_rollout_that_fails_leaves_the_others_written_and_exits_non_zero(run_dir, tmp_path,
                                                                           monkeypatch):
    """The batch policy: the rollouts that ran are written, the failure is named, exit 4."""
    from sas_pipe.errors import SasPipeError
    from sas_pipe.evaluate import stage

    run = shutil.copytree(run_dir, tmp_path / "run")
    shutil.rmtree(run / EVALUATE_DIR / "parts", ignore_errors=True)
    real = stage.run_one

    def replay_breaks(task):
        if task.role == "replay":
            raise SasPipeError("the replay's start state does not restore")
        return real(task)

    monkeypatch.setattr(stage, "run_one", replay_breaks)
    segment = policy_segment(run)
    result = CliRunner().invoke(main, ["evaluate", str(run), "--heldout", "1", "--segments",
                                       segment, "--horizon", "0.6", "--spaces", "chosen"])
    assert result.exit_code == 4   # the batch policy: the others are written
    (line,) = result.stderr.strip().splitlines()
    assert line.endswith(f"/{segment}/demonstration: the replay's start state does not restore")
    assert "1 rollout(s) failed to run (one line each on stderr)" in result.stdout
    table = pl.read_parquet(run / EVALUATE_DIR / EVALUATION_FILE)
    assert table["role"].to_list() == ["chosen"]


def test_segments_auto_on_a_selection_made_on_the_recorded_segments_is_one_line(run_dir):
    result = CliRunner().invoke(main, ["evaluate", str(run_dir), "--segments", "auto",
                                       "--heldout", "0"])
    _fails_with_one_line(result, "the selection was made on the recorded segments")
    assert "--segments recorded" in result.output

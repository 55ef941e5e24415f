"""refine on a selection made on the phase level: a skill's episodes start where evaluate's
rollout of it starts (its first step in the log), so its fitted policy's first evaluation is
evaluate's rollout of it."""

from __future__ import annotations

import polars as pl
from click.testing import CliRunner

from sas_pipe.artifacts.evaluation import EVALUATE_DIR
from sas_pipe.cli import main
from sas_pipe.refine import outputs as O
from sas_pipe.refine.learner import goal_return
from sas_pipe.refine.stage import goal_reward
from tests.evaluate.test_phase_rollouts import later_skill


def test_a_later_skills_first_evaluation_is_evaluates_rollout_of_it(run_copy):
    r = CliRunner().invoke(main, ["select", str(run_copy), "--segments", "phases", "-w", "1"])
    assert r.exit_code == 0, r.output
    level, skill = later_skill(run_copy)
    r = CliRunner().invoke(main, ["evaluate", str(run_copy), "-c", "segments=phases",
                                  "--segments", skill, "--heldout", "0", "--spaces", "chosen",
                                  "--no-replay", "-q"])
    assert r.exit_code == 0, r.output
    row = pl.read_parquet(run_copy / EVALUATE_DIR / "evaluation.parquet").row(0, named=True)
    r = CliRunner().invoke(main, ["refine", str(run_copy), "--segments", skill, "--spaces",
                                  "chosen", "--from", "fitted", "--heldout", "0", "--samples",
                                  "1", "--episodes", "1"])
    assert r.exit_code == 0, r.output
    curves = pl.read_parquet(run_copy / O.REFINE_DIR / O.CURVES_FILE)
    first = curves.filter(pl.col("episode") == 0).row(0, named=True)
    assert (first["segment"], first["abstraction"]) == (skill, row["abstraction"])
    assert first["success_rate"] == float(row["success"])
    assert first["mean_return"] == goal_return(row["success"], row["steps"], goal_reward())
    # a name that is not a skill of the level: one line naming them
    r = CliRunner().invoke(main, ["refine", str(run_copy), "--segments", "turn", "--heldout",
                                  "0"])
    assert r.exit_code != 0 and len(r.output.strip().splitlines()) == 1
    assert "unknown segment 'turn'" in r.output and level.names[0] in r.output

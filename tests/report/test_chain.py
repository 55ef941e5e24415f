"""report shows `evaluate --chain`'s episodes: a section of summary.md and chain.png.

Known answers on a small exact chain table: three episodes of three skills, one done, one
failed in the second skill, one in the first; per-skill rollouts in evaluation.parquet give
the bound."""

from __future__ import annotations

import math

import cv2
import polars as pl

from sas_pipe.artifacts.chain import CHAIN_SCHEMA, chain_path, chain_section, write_chain
from sas_pipe.artifacts.evaluation import EVALUATE_DIR, EVALUATION_FILE
from sas_pipe.report.figures import chain_figure, chain_plot

SKILLS = [("push", "DoorBlob"), ("traverse", "SonarHole"), ("turn", "Arm")]
# demo -> outcome per skill: True reached, False failed at the horizon, None not run
EPISODES = {"d0": [True, True, True], "d1": [True, False, None], "d2": [False, None, None]}


def chain_table() -> pl.DataFrame:
    rows = []
    for demo, outcome in EPISODES.items():
        done = all(outcome)
        for k, ((skill, space), reached) in enumerate(zip(SKILLS, outcome)):
            rows.append({"demo_id": demo, "seed": 0, "heldout": True, "skill_index": k,
                         "skill": skill, "space": space, "start_step": 10 * k,
                         "end_step": 10 * k + 4, "max_steps": 20, "reached": bool(reached),
                         "end_reason": ("goal" if reached else "not_run" if reached is None
                                        else "horizon"),
                         "goal_residual": 0.0, "off_support_frac": 0.0, "task_success": done,
                         "wall_s": 1.0})
    return pl.DataFrame(rows, schema=CHAIN_SCHEMA)


def test_the_section_counts_each_skill_of_the_episodes_that_got_to_it(tmp_path):
    assert chain_section(tmp_path) == ""   # not chained: nothing
    write_chain(chain_table(), chain_path(tmp_path))
    text = chain_section(tmp_path, "figures/chain.png")
    assert "| push | DoorBlob | 2 | 3 |" in text
    assert "| traverse | SonarHole | 1 | 2 |" in text
    assert "| turn | Arm | 1 | 1 |" in text
    assert "**Task success: 1 of 3.**" in text and "bound" not in text
    assert text.rstrip().endswith("Figure: [chain.png](figures/chain.png)")


def test_the_bound_is_the_product_of_the_skills_own_rates(tmp_path):
    write_chain(chain_table(), chain_path(tmp_path))
    wins = {"push": 3, "traverse": 2, "turn": 1}   # of the 3 starts, per skill
    rows = [{"demo_id": d, "segment": skill, "abstraction": space, "role": "chosen",
             "success": i < wins[skill]}
            for skill, space in SKILLS for i, d in enumerate(EPISODES)]
    pl.DataFrame(rows).write_parquet(tmp_path / EVALUATE_DIR / EVALUATION_FILE)
    bound = math.prod(w / 3 for w in wins.values())
    assert f"from the same starts: {100 * bound:.0f} %." in chain_section(tmp_path)


def test_the_figure_has_a_cell_per_episode_and_skill(tmp_path):
    fig = chain_plot(chain_table())
    (ax,) = fig.axes
    grid = ax.images[0].get_array()
    assert grid.shape == (3, 3)
    assert grid.tolist() == [[3, 3, 3], [3, 1, 0], [1, 0, 0]]   # reached, failed, not run
    assert "1 of 3 episodes done" in ax.get_title()
    path = chain_figure(chain_table(), tmp_path / "chain.png")
    image = cv2.imread(str(path))
    assert image is not None and image.shape[0] > 100 and image.shape[1] > 100


def test_the_learned_switchs_handovers_are_told_from_goals_reached(tmp_path):
    """A handover by the learned switch counts as reached, but the section, the printed lines
    and the figure say whether the skill's goal test held there."""
    from sas_pipe.artifacts.chain import ChainResult

    t = chain_table().with_columns(
        end_reason=pl.when(pl.col("end_reason") == "goal").then(pl.lit("switch"))
        .otherwise(pl.col("end_reason")),
        goal_residual=pl.when((pl.col("demo_id") == "d1") & (pl.col("skill") == "push"))
        .then(0.5).otherwise(pl.col("goal_residual")))
    write_chain(t, chain_path(tmp_path))
    text = chain_section(tmp_path)
    assert "learned switch" in text and "| push | DoorBlob | 2 | 3 | 1 of 2 |" in text
    lines = ChainResult(t, chain_path(tmp_path), None, {}).lines()
    assert any(line.endswith("push 1/2, traverse 1/1, turn 1/1") for line in lines), lines
    grid = chain_plot(t).axes[0].images[0].get_array()
    assert grid.tolist() == [[3, 3, 3], [2, 1, 0], [1, 0, 0]]   # d1's push: switched, no goal


def test_the_recording_gets_each_chained_episode_beside_its_demonstration(tmp_path):
    """chain_paths.parquet read back as rollouts of segment "chain": per episode the chained
    path (role chosen, the task's success) and the demonstration's (role replay), exactly."""
    import numpy as np

    from sas_pipe.artifacts.chain import chain_paths_path
    from sas_pipe.artifacts.evaluation import PATH_KEY
    from sas_pipe.evaluate.chain import chain_paths
    from sas_pipe.report.rollouts import read_chain_rollouts, read_rollouts

    assert read_chain_rollouts(tmp_path) == []   # not chained: nothing
    table = chain_table()
    write_chain(table, chain_path(tmp_path))
    path = {d: {"chained": {"base": [[i, 0.0, 0.1] for i in range(n)],
                            "wrist": [[i, 1.0, 0.5] for i in range(n)]},
                "demonstration": {"base": [[0.0, i, 0.1] for i in range(3)],
                                  "wrist": [[0.0, i, 0.5] for i in range(3)]}}
            for d, n in (("d0", 4), ("d1", 2), ("d2", 1))}
    rows = [{**r, PATH_KEY: path[r["demo_id"]]} for r in table.iter_rows(named=True)]
    chain_paths(rows).write_parquet(chain_paths_path(tmp_path))
    got = read_rollouts(tmp_path)   # no evaluation.parquet: the chain's alone
    assert [(r.demo_id, r.segment, r.role, r.success) for r in got] == [
        ("d0", "chain", "replay", True), ("d0", "chain", "chosen", True),
        ("d1", "chain", "replay", True), ("d1", "chain", "chosen", False),
        ("d2", "chain", "replay", True), ("d2", "chain", "chosen", False)]
    assert np.array_equal(got[1].base_xyz, np.array(path["d0"]["chained"]["base"]))
    assert np.array_equal(got[4].wrist_xyz, np.array(path["d2"]["demonstration"]["wrist"]))

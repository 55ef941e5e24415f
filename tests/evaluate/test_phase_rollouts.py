"""evaluate --segments phases without --chain: one rollout per skill of the phase level, from
its first step in the held-out log, reached by the logged commands from its segment's saved
start (closedloop/rollout.advance_logged)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.artifacts.evaluation import EVALUATE_DIR
from sas_pipe.cli import main

from .conftest import HELDOUT
from .test_chain import _copy


def test_the_logged_commands_reproduce_the_next_segments_saved_start(demo):
    """The ground a later phase's start stands on: from a segment's restored start its logged
    commands reach the state the recorder saved at the next segment's start, to the last bit."""
    from sas_pipe.closedloop.rollout import advance_logged
    from sas_pipe.closedloop.startstate import restore_segment_start

    log, track = demo
    names = list(log.spans)
    for a, b in itertools.pairwise(names):
        ep = restore_segment_start(log, a)
        try:
            advance_logged(ep, track, log.spans[a].first_step, log.spans[b].first_step)
            got = [np.asarray(x, float) for x in ep.points()]
        finally:
            ep.close()
        saved = restore_segment_start(log, b)
        try:
            want = [np.asarray(x, float) for x in saved.points()]
        finally:
            saved.close()
        assert all(np.array_equal(g, w) for g, w in zip(got, want)), (a, b)


@pytest.fixture(scope="module")
def phase_run(run_dir, tmp_path_factory):
    run = _copy(run_dir, tmp_path_factory.mktemp("phase_rollouts") / "run")
    r = CliRunner().invoke(main, ["select", str(run), "--segments", "phases", "-w", "1"])
    assert r.exit_code == 0, r.output
    return run


def later_skill(run):
    """A skill of the level that is not its segment's first and has a chosen space."""
    from sas_pipe.artifacts.selection import load_phase_level

    level = load_phase_level(run)
    sel = pl.read_parquet(run / "selection" / "selection.parquet")
    chosen = set(sel.filter(pl.col("selected"))["segment"].to_list())
    later = [n for n in level.names if not level.first_of_segment(n) and n in chosen]
    if not later:
        pytest.skip("the tiny selection chose a space for no later skill of a segment")
    return level, later[0]


def test_a_later_skill_starts_at_its_first_step_and_its_replay_reaches_its_goal(phase_run):
    from sas_pipe.closedloop.phases import phase_step_sets
    from sas_pipe.closedloop.startstate import read_demo_log

    level, skill = later_skill(phase_run)
    r = CliRunner().invoke(main, ["evaluate", str(phase_run), "--segments", "phases",
                                  "--heldout", "1", "--spaces", "chosen", "-q"])
    assert r.exit_code == 0, r.output
    table = pl.read_parquet(phase_run / EVALUATE_DIR / "evaluation.parquet")
    assert set(table["segment"].to_list()) <= set(level.names)
    rows = table.filter(pl.col("segment") == skill)
    assert sorted(rows["role"].to_list()) == ["chosen", "replay"]
    log = read_demo_log(phase_run / EVALUATE_DIR / "logs" / f"{HELDOUT}.mcap")
    steps = phase_step_sets(log)
    n = sum(len(steps.get(p, ())) for p in level.members(skill))
    assert rows["demo_steps"].to_list() == [n, n]
    assert rows["segment_index"].to_list() == [level.index(skill)] * 2
    policy = rows.filter(pl.col("role") == "chosen").row(0, named=True)
    assert policy["max_steps"] == math.ceil(1.5 * n)
    # the demonstrator's own commands from the skill's start end its last phase where the
    # demonstrator did: its goal test holds (a known answer the restored start must give)
    replay = rows.filter(pl.col("role") == "replay").row(0, named=True)
    assert replay["success"], replay
    # the rollout starts in the state the log was in at the skill's first step (its /tf)
    from sas_pipe.evaluate.tasks import load_start_log

    first = min(s for p in level.members(skill) for s in steps.get(p, ()))
    assert first > log.spans[level.segment(skill)].first_step
    _, track = load_start_log(str(log.path))
    paths = pl.read_parquet(phase_run / EVALUATE_DIR / "paths.parquet")
    for role in ("chosen", "replay"):
        start = paths.filter((pl.col("segment") == skill) & (pl.col("role") == role)
                             ).sort("step").row(0, named=True)
        got = np.array([start["base_x"], start["base_y"], start["base_z"]])
        np.testing.assert_allclose(got, track.base_xyz[first], rtol=0, atol=1e-9)


def test_the_handoff_and_derived_goals_are_refused_with_the_phases_in_one_line(phase_run):
    for extra in (["--handoff"], ["--goal-test", "derived"]):
        r = CliRunner().invoke(main, ["evaluate", str(phase_run), "--segments", "phases",
                                      "--heldout", "1", *extra])
        assert r.exit_code != 0 and len(r.output.strip().splitlines()) == 1, r.output

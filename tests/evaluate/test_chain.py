"""`sas-pipe evaluate --chain` on the tiny run: the skills' policies run one after another from
one held-out start, the switch at the goal test, the horizon rule, reuse, and bad input."""

from __future__ import annotations

import itertools
import json
import math
import shutil

import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.artifacts.chain import CHAIN_FILE, CHAIN_SCHEMA, load_chain
from sas_pipe.artifacts.evaluation import EVALUATE_DIR
from sas_pipe.cli import main
from sas_pipe.robot.spangle.constants import SEGMENTS

from .conftest import HELDOUT, policy_fit


def _copy(run, to):
    """`run` copied to `to` without evaluate's outputs (its held-out logs kept)."""
    shutil.copytree(run, to)
    for p in (to / EVALUATE_DIR).iterdir():
        if p.name != "logs":
            shutil.rmtree(p) if p.is_dir() else p.unlink()
    return to


@pytest.fixture(scope="module")
def chain_run(run_dir, tmp_path_factory):
    return _copy(run_dir, tmp_path_factory.mktemp("chain") / "run")


def _chosen(run) -> list[str]:
    sel = pl.read_parquet(run / "selection" / "selection.parquet").filter(pl.col("selected"))
    return [s for s in SEGMENTS if s in set(sel["segment"].to_list())]


def _last_pair(run) -> list[str]:
    """The last two consecutive segments that both have a chosen space."""
    chosen = _chosen(run)
    pairs = [[a, b] for a, b in itertools.pairwise(SEGMENTS) if a in chosen and b in chosen]
    if not pairs:
        pytest.skip("the tiny selection chose no two consecutive segments")
    return pairs[-1]


def _invoke(run, *args):
    return CliRunner().invoke(main, ["evaluate", str(run), "--chain", "--heldout", "1", *args])


def test_a_chain_of_two_skills_switches_at_the_goal_test(chain_run):
    from sas_pipe.evaluate.tasks import load_start_log

    pair = _last_pair(chain_run)
    r = _invoke(chain_run, "--segments", ",".join(pair))
    assert r.exit_code == 0, r.output
    table = load_chain(chain_run)
    assert dict(table.schema) == CHAIN_SCHEMA
    assert table["skill"].to_list() == pair and table["demo_id"].to_list() == [HELDOUT] * 2
    assert table["skill_index"].to_list() == [SEGMENTS.index(s) for s in pair]
    log, track = load_start_log(str(chain_run / EVALUATE_DIR / "logs" / f"{HELDOUT}.mcap"))
    first, second = table.iter_rows(named=True)
    # the first skill starts at its saved start state; each horizon is the --horizon rule
    assert first["start_step"] == log.spans[pair[0]].first_step
    for row in (first, second):
        assert row["max_steps"] == math.ceil(1.5 * log.spans[row["skill"]].n_steps)
    assert 0 <= first["end_step"] - first["start_step"] <= first["max_steps"]
    if first["reached"]:
        # the next skill takes over at the step the goal held, in the same simulation
        assert first["end_reason"] == "goal" and first["goal_residual"] == 0.0
        assert second["start_step"] == first["end_step"]
        assert second["end_reason"] in ("goal", "horizon")
    else:
        assert first["end_step"] - first["start_step"] == first["max_steps"]
        assert second["end_reason"] == "not_run" and second["start_step"] is None
    assert table["task_success"].to_list() == [first["reached"] and second["reached"]] * 2
    # the episode's path (every state it visited) beside the demonstration's over both skills
    paths = pl.read_parquet(chain_run / EVALUATE_DIR / "chain_paths.parquet")
    ran = (second["end_step"] if second["start_step"] is not None else first["end_step"])
    assert paths.filter(pl.col("role") == "chosen").height == ran - first["start_step"] + 1
    demo = paths.filter(pl.col("role") == "replay").sort("step")
    end = min(log.spans[pair[1]].last_step + 1, track.n_steps - 1)
    assert demo.height == end - first["start_step"] + 1
    assert demo.row(0, named=True)["base_x"] == track.base_xyz[first["start_step"], 0]
    lines = r.output.splitlines()
    assert lines[0].startswith("evaluate --chain: 1 episode(s)")
    assert lines[1].startswith(f"  {HELDOUT}: ")
    assert any(line.startswith("task success: ") for line in lines)
    # the rerun reuses the stored episode (same key): the same rows, its wall time included
    part = next((chain_run / EVALUATE_DIR / "parts" / HELDOUT).glob("chain__*.json"))
    before = part.stat().st_mtime_ns
    again = _invoke(chain_run, "--segments", ",".join(pair))
    assert again.exit_code == 0, again.output
    assert load_chain(chain_run).equals(table) and part.stat().st_mtime_ns == before


def test_a_one_skill_chain_is_evaluates_rollout_and_deterministic(chain_run):
    """Chained alone, a skill runs exactly as evaluate's rollout of it from the same start (the
    same restore, priming, featurizer and policy): the same outcome in the same steps; and a
    second run of the episode gives the same rows."""
    from sas_pipe.closedloop.chain import run_chain
    from sas_pipe.closedloop.rollout import rollout
    from sas_pipe.evaluate.tasks import load_start_log

    segment, fit = policy_fit(chain_run)
    log, track = load_start_log(str(chain_run / EVALUATE_DIR / "logs" / f"{HELDOUT}.mcap"))
    ref = rollout(log, track, segment, fit, horizon_factor=0.8)
    a = run_chain(log, track, [(segment, fit)], horizon_factor=0.8)
    b = run_chain(log, track, [(segment, fit)], horizon_factor=0.8)
    assert a == b
    (o,) = a
    assert o.reached == ref.success and o.max_steps == ref.max_steps
    # a rollout counts the step the goal held at; the chain names the step it held at
    assert o.end_step - o.start_step == (ref.steps - 1 if ref.success else ref.steps)
    assert o.residual == pytest.approx(ref.residual, abs=1e-12)


def test_bad_chain_input_is_one_line_and_writes_nothing(run_dir, tmp_path):
    run = _copy(run_dir, tmp_path / "run")
    chosen = _chosen(run)
    r = _invoke(run, "--segments", "approach,turn")
    assert r.exit_code != 0
    (line,) = r.output.strip().splitlines()
    assert line.startswith("error:") and "consecutive segments" in line, line
    missing = [s for s in SEGMENTS if s not in chosen]
    if missing:   # a segment the selection chose no space for cannot be chained
        r = _invoke(run, "--segments", missing[0])
        (line,) = r.output.strip().splitlines()
        assert r.exit_code != 0 and f"no chosen space for segment {missing[0]!r}" in line
    r = _invoke(run, "--segments", "dance")
    (line,) = r.output.strip().splitlines()
    assert r.exit_code != 0 and "unknown segment 'dance'" in line
    assert not (run / EVALUATE_DIR / CHAIN_FILE).exists()
    assert "evaluate_chain" not in json.loads((run / "manifest.json").read_text())["stages"]


def test_the_bound_is_the_product_of_the_same_starts_per_skill_rates(tmp_path):
    """Known answers on a small exact table: the rates come from the chained spaces' own
    rollouts from the chain's starts only (not the replay, not another space, not another
    start), and the bound is their product."""
    from sas_pipe.artifacts.chain import ChainResult, skill_rates

    ev = pl.DataFrame({
        "demo_id": ["a", "b", "a", "b", "a", "b", "c", "a"],
        "segment": ["push", "push", "traverse", "traverse", "push", "push", "push", "push"],
        "abstraction": ["P", "P", "T", "T", "demonstration", "demonstration", "P", "Q"],
        "role": ["chosen", "chosen", "chosen", "chosen", "replay", "replay", "chosen",
                 "worst"],
        "success": [True, False, True, True, True, True, False, False]})
    spaces = {"push": "P", "traverse": "T"}
    rates = skill_rates(ev, ["a", "b"], ["push", "traverse"], spaces)
    assert rates == {"push": (1, 2), "traverse": (2, 2)}
    assert skill_rates(ev, ["a", "b", "d"], ["push", "traverse"], spaces) is None
    rows = [{"demo_id": d, "seed": 0, "heldout": True, "skill_index": i + 4, "skill": s,
             "space": spaces[s], "start_step": 0, "end_step": 1, "max_steps": 5,
             "reached": ok, "end_reason": "goal" if ok else reason, "goal_residual": 0.0,
             "off_support_frac": 0.0, "task_success": done, "wall_s": 1.0}
            for d, done, outcome in (("a", True, [(True, ""), (True, "")]),
                                     ("b", False, [(False, "horizon"), (False, "not_run")]))
            for i, (s, (ok, reason)) in enumerate(zip(["push", "traverse"], outcome))]
    res = ChainResult(pl.DataFrame(rows, schema=CHAIN_SCHEMA), tmp_path / CHAIN_FILE, rates, {})
    assert res.bound == 0.5
    lines = res.lines()
    assert lines[1:3] == ["  a: 2/2 skills, task done", "  b: 0/2 skills, failed in push"]
    assert lines[3] == ("reached per skill (of the episodes that got to it): push P 1/2, "
                        "traverse T 1/1")
    assert lines[4].startswith("task success: 1/2 (50%); bound, the product of the per-skill "
                               "rates") and lines[4].endswith("50% (push 1/2, traverse 2/2)")
    assert ChainResult(res.table, res.path, None, {}).bound is None


def _chosen_fit(run, segment):
    from sas_pipe.artifacts.selection import load_fits, load_selection

    sel = load_selection(run)
    name = sel.filter((pl.col("segment") == segment) & pl.col("selected"))["abstraction"][0]
    return load_fits(run)[(segment, name)]


def test_on_horizon_next_hands_over_where_the_horizon_ran_out(chain_run):
    """--on-horizon next: a skill whose horizon runs out hands over to the next skill at that
    step (reached False, end reason horizon) instead of failing the episode; the observer sees
    every skill's states and its end; a bad value is rejected."""
    from sas_pipe.closedloop.chain import run_chain
    from sas_pipe.evaluate.tasks import load_start_log

    pair = _last_pair(chain_run)
    skills = [(s, _chosen_fit(chain_run, s)) for s in pair]
    log, track = load_start_log(str(chain_run / EVALUATE_DIR / "logs" / f"{HELDOUT}.mcap"))
    # a horizon of a few steps: the first skill cannot reach its goal in it (40+ demonstrated)
    factor = 3 / log.spans[pair[0]].n_steps
    failed = run_chain(log, track, skills, horizon_factor=factor)
    seen: list[tuple[int, int, bool]] = []
    handed = run_chain(log, track, skills, horizon_factor=factor, on_horizon="next",
                       observer=lambda k, step, ep, phi: seen.append((k, step, phi is None)))
    first = failed[0]
    assert not first.reached and first.end_reason == "horizon" and first.max_steps == 3
    assert failed[1].end_reason == "not_run" and failed[1].start_step is None
    # the same first skill, then the next one from the step where its horizon ran out
    assert handed[0] == first
    second = handed[1]
    assert second.start_step == first.end_step and second.end_reason in ("goal", "horizon")
    assert second.end_step - second.start_step <= second.max_steps
    # the observer: each skill's every step before its action, then its end (phi None)
    ends = [(k, step) for k, step, end in seen if end]
    assert ends == [(0, first.end_step), (1, second.end_step)]
    assert [step for k, step, end in seen if k == 0 and not end] == list(
        range(first.start_step, first.end_step))
    with pytest.raises(ValueError, match="on_horizon 'later'"):
        run_chain(log, track, skills, on_horizon="later")


def test_on_horizon_next_task_success_is_the_last_skills_goal(chain_run, tmp_path):
    """With --on-horizon next an episode's task_success is its last skill's goal test, whatever
    the skills before it reached (the default: every skill reached its goal); the option is
    part of the stored episode's key and file name; a bad value is one line."""
    from sas_pipe.errors import ConfigError
    from sas_pipe.evaluate.chain import ChainTask, part_path, run_episode, task_key
    from sas_pipe.evaluate.config import EvaluateConfig
    from sas_pipe.evaluate.tasks import load_start_log

    pair = _last_pair(chain_run)
    skills = tuple((s, _chosen_fit(chain_run, s)) for s in pair)
    path = str(chain_run / EVALUATE_DIR / "logs" / f"{HELDOUT}.mcap")
    log, _ = load_start_log(path)
    factor = 3 / log.spans[pair[0]].n_steps
    tasks = [ChainTask(path, True, skills, factor, str(tmp_path), on_horizon=how)
             for how in ("fail", "next")]
    assert task_key(tasks[0]) != task_key(tasks[1])
    assert part_path(tasks[0]).name == f"chain__{pair[0]}-{pair[1]}.json"
    assert part_path(tasks[1]).name == f"chain__{pair[0]}-{pair[1]}__next.json"
    failed, handed = (run_episode(t) for t in tasks)
    assert [r["end_reason"] for r in failed] == ["horizon", "not_run"]
    assert not any(r["task_success"] for r in failed)
    assert handed[0]["end_reason"] == "horizon" and not handed[0]["reached"]
    assert [r["task_success"] for r in handed] == [handed[1]["reached"]] * 2
    with pytest.raises(ConfigError, match="on_horizon"):
        EvaluateConfig(on_horizon="later")


def test_horizons_from_given_lengths_not_the_logs(chain_run):
    """run_chain's `lengths`: each skill's horizon is ceil(factor x its given steps), not its
    steps in the start log (a hand-over at the horizon must not know the demonstrator's)."""
    from sas_pipe.closedloop.chain import run_chain
    from sas_pipe.evaluate.tasks import load_start_log

    pair = _last_pair(chain_run)
    skills = [(s, _chosen_fit(chain_run, s)) for s in pair]
    log, track = load_start_log(str(chain_run / EVALUATE_DIR / "logs" / f"{HELDOUT}.mcap"))
    out = run_chain(log, track, skills, horizon_factor=1.5, on_horizon="next",
                    lengths={pair[0]: 2, pair[1]: 7})
    assert [o.max_steps for o in out] == [3, 11]
    assert out[0].end_step - out[0].start_step <= 3


def test_training_lengths_are_the_tables_median_steps(chain_run):
    """training_lengths: per skill the median over the training tables of its rows, rounded
    up, checked against the tables counted here; a skill no table has is one line."""
    import numpy as np

    from sas_pipe.artifacts.selection import fitted_tables
    from sas_pipe.errors import RunDirError
    from sas_pipe.evaluate.chain import training_lengths

    pair = _last_pair(chain_run)
    got = dict(training_lengths(chain_run, pair, None))
    for s in pair:
        n = [pl.read_parquet(p, columns=["segment"]).filter(pl.col("segment") == s).height
             for p in fitted_tables(chain_run)]
        assert got[s] == int(np.ceil(np.median([k for k in n if k > 0])))
    with pytest.raises(RunDirError, match="no training table has nowhere"):
        training_lengths(chain_run, ["nowhere"], None)

"""evaluate's derived goal tests, the learned switch and the chain of phases on the tiny run:
what is derived from which logs, reuse, the options, and bad input as one line."""

from __future__ import annotations

import json
import math
import shutil

import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.artifacts.chain import load_chain
from sas_pipe.artifacts.evaluation import EVALUATE_DIR
from sas_pipe.artifacts.goaltests import GOAL_TESTS_FILE, SWITCHES_FILE
from sas_pipe.cli import main
from sas_pipe.engine import EngineConfig
from sas_pipe.errors import ConfigError, RunDirError
from sas_pipe.evaluate.config import EvaluateConfig
from sas_pipe.robot.spangle.constants import SEGMENTS

from .conftest import DEMO, HELDOUT
from .test_chain import _copy, _last_pair

ENGINE = EngineConfig(workers=1, progress=False)


@pytest.fixture(scope="module")
def run(run_dir, tmp_path_factory):
    return _copy(run_dir, tmp_path_factory.mktemp("derived") / "run")


def test_goal_tests_come_from_the_training_demonstrations_end_states(run):
    from sas_pipe.closedloop.startstate import read_demo_log, restore_segment_start
    from sas_pipe.evaluate.goaltests import goal_specs

    specs = goal_specs(run, "derived", 0.95, ENGINE)
    path = run / EVALUATE_DIR / GOAL_TESTS_FILE
    stored = json.loads(path.read_text())
    assert stored["demos"] == [DEMO] and set(stored["skills"]) == set(SEGMENTS)
    log = read_demo_log(run / "logs" / f"{DEMO}.mcap")
    robot = log.robot
    ep = restore_segment_start(log, "grasp")   # where the demonstration ended the approach
    try:
        q, events = robot.goal_state("approach", ep)
    finally:
        ep.close()
    bands = {b.name: b for b in specs["approach"].bands}
    assert set(bands) == {"along_m", "lateral_m", "heading_rad"} and events
    for name, b in bands.items():   # one demonstration: the centre is its end, the floor holds
        assert b.centre == pytest.approx(q[name], abs=1e-12)
        assert (b.spread, b.tol) == (0.0, robot.goal_floors["approach"][name])
    assert specs["grasp"].bands == () and specs["traverse"].n == 0
    # the demonstration's own end passes the derived test of every skill it ended
    assert specs["approach"].events_held == 1 and specs["reposition"].events_held == 1
    before = path.stat().st_mtime_ns   # derived again only when stale
    assert goal_specs(run, "derived", 0.95, ENGINE) == specs
    assert path.stat().st_mtime_ns == before
    goal_specs(run, "derived", 0.5, ENGINE)
    assert json.loads(path.read_text())["quantile"] == 0.5
    assert goal_specs(run, "demonstrator", 0.95, ENGINE) is None


def test_the_derived_goal_is_part_of_a_rollouts_key(run):
    import dataclasses

    from sas_pipe.evaluate.goaltests import goal_specs
    from sas_pipe.evaluate.tasks import Task, task_key

    specs = goal_specs(run, "derived", 0.95, ENGINE)
    log = str(run / EVALUATE_DIR / "logs" / f"{HELDOUT}.mcap")
    t = Task(log, True, "approach", "replay", 0, None, 1.5, None, str(run / EVALUATE_DIR))
    keys = {task_key(t), task_key(dataclasses.replace(t, goal=specs["approach"])),
            task_key(dataclasses.replace(t, goal=specs["grasp"]))}
    assert len(keys) == 3


def test_missing_training_logs_are_one_line(run, tmp_path):
    from sas_pipe.evaluate.goaltests import goal_specs

    bare = _copy(run, tmp_path / "run")
    shutil.rmtree(bare / "logs")
    with pytest.raises(RunDirError, match="end states") as e:
        goal_specs(bare, "derived", 0.95, ENGINE)
    assert "\n" not in str(e.value)
    assert not (bare / EVALUATE_DIR / GOAL_TESTS_FILE).exists()


@pytest.mark.parametrize("field,value", [("goal_test", "oracle"), ("goal_quantile", 0.0),
                                         ("goal_quantile", 2.0), ("termination", "timer"),
                                         ("segments", "skills")])
def test_bad_settings_are_rejected(field, value):
    with pytest.raises(ConfigError):
        EvaluateConfig(**{field: value})


def test_the_learned_switch_hands_over_from_its_classifier(run):
    pair = _last_pair(run)
    r = CliRunner().invoke(main, ["evaluate", str(run), "--chain", "--heldout", "1",
                                  "--segments", ",".join(pair), "--termination", "learned"])
    assert r.exit_code == 0, r.output
    table = load_chain(run)
    first, second = table.iter_rows(named=True)
    assert first["end_reason"] in ("switch", "horizon")   # never the goal test
    assert second["end_reason"] in ("goal", "horizon", "not_run")
    if first["end_reason"] == "switch":
        assert second["start_step"] == first["end_step"]
    (c,) = json.loads((run / EVALUATE_DIR / SWITCHES_FILE).read_text())["switches"]
    assert (c["after"], c["skill"], c["n_pos"]) == (pair[0], pair[1], 1)
    assert (run / EVALUATE_DIR / "parts" / HELDOUT
            / f"chain__{pair[0]}-{pair[1]}__learned.json").is_file()


def test_a_chain_of_phases_runs_each_skill_of_the_level(run, tmp_path):
    from sas_pipe.artifacts.selection import load_phase_level
    from sas_pipe.closedloop.phases import phase_steps
    from sas_pipe.closedloop.startstate import read_demo_log

    ph = _copy(run, tmp_path / "ph")
    r = CliRunner().invoke(main, ["select", str(ph), "--segments", "phases", "-w", "1"])
    assert r.exit_code == 0, r.output
    robot = read_demo_log(ph / "logs" / f"{DEMO}.mcap").robot
    level = load_phase_level(ph)
    # the level covers the robot's phases once each, in order, within segments
    assert [p for _, members, _ in level.skills for p in members] == list(robot.phases)
    sel = pl.read_parquet(ph / "selection" / "selection.parquet")
    assert set(sel["segment"].to_list()) <= set(level.names)
    chosen = set(sel.filter(pl.col("selected"))["segment"].to_list())
    # a segment every skill of which has a chosen space
    seg = next((s for s in reversed(SEGMENTS)
                if all(n in chosen for n in level.names if level.segment(n) == s)), None)
    if seg is None:
        pytest.skip("the tiny selection chose a space for no segment's every skill")
    names = [n for n in level.names if level.segment(n) == seg]
    r = CliRunner().invoke(main, ["evaluate", str(ph), "--chain", "--heldout", "1",
                                  "--segments", ",".join(names)])
    assert r.exit_code == 0, r.output
    table = load_chain(ph)
    assert table["skill"].to_list() == names
    assert table["skill_index"].to_list() == [robot.phases.index(level.members(n)[0])
                                              for n in names]
    log = read_demo_log(ph / EVALUATE_DIR / "logs" / f"{HELDOUT}.mcap")
    steps = phase_steps(log)
    assert table["max_steps"].to_list() == [
        math.ceil(1.5 * sum(steps.get(p, 0) for p in level.members(n))) for n in names]
    assert table["start_step"][0] == log.spans[seg].first_step
    # a skill not of the level: one line naming the known ones
    r = CliRunner().invoke(main, ["evaluate", str(ph), "--chain", "--heldout", "1",
                                  "--segments", f"{seg}.nope"])
    assert r.exit_code != 0 and len(r.output.strip().splitlines()) == 1
    assert "unknown segment" in r.output and level.names[0] in r.output
    # per-skill rollouts of the level: tests/evaluate/test_phase_rollouts.py


def test_a_chain_of_phases_must_start_at_a_skills_first_phase(run):
    from sas_pipe.closedloop.chain import run_chain
    from sas_pipe.evaluate.tasks import load_start_log

    log, track = load_start_log(str(run / EVALUATE_DIR / "logs" / f"{HELDOUT}.mcap"))
    with pytest.raises(ValueError, match="first phase"):
        run_chain(log, track, [("grasp.insert", None)])

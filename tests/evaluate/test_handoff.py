"""The handoff test: the next segment's own controller run from where a skill left off, and its
no-policy control, on the suite's held-out recording."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.artifacts.evaluation import EVALUATE_DIR, EVALUATION_FILE, SCHEMA
from sas_pipe.cli import main
from sas_pipe.closedloop.handoff import (
    controller_reaches,
    handoff_control,
    handoff_from,
    next_segment,
    restore_state,
    save_state,
)
from sas_pipe.closedloop.startstate import restore_segment_start

from .conftest import HELDOUT, policy_segment


@pytest.fixture(scope="module")
def heldout(run_dir):
    from sas_pipe.evaluate.tasks import load_start_log

    return load_start_log(str(run_dir / EVALUATE_DIR / "logs" / f"{HELDOUT}.mcap"))[0]


def test_a_saved_state_restores_exactly(heldout):
    ep = restore_segment_start(heldout, "turn")
    try:
        ep.physics(24)    # somewhere no log saved
        bullet, snap = save_state(ep, 7)
        pose, q = ep.robot.base_pose()[0], ep.robot.arm_positions()
        latched = ep.world.latched
    finally:
        ep.close()
    again = restore_state(heldout, bullet, snap)
    try:
        assert np.array_equal(again.robot.base_pose()[0], pose)
        assert np.array_equal(again.robot.arm_positions(), q)
        assert again.world.latched == latched and again.step_count == 7
    finally:
        again.close()


def test_the_demonstrators_handoff_holds_and_the_control_from_afar_fails(heldout):
    """Where the demonstrator ended the grasp (the turn's saved start), the turn's controller
    entered from the state alone releases the latch; from the approach's start, 4 m from the
    door, the grasp's controller cannot reach the hub: the control fails."""
    bullet, snap = heldout.states["turn"]
    assert handoff_from(heldout, "grasp", bullet, snap)
    assert handoff_control(heldout, "approach") is False
    ep = restore_segment_start(heldout, "turn")
    try:
        reached, steps = controller_reaches(ep, "turn", heldout.spans["turn"].first_step)
    finally:
        ep.close()
    assert reached and 0 < steps <= 2 * heldout.spans["turn"].n_steps
    assert next_segment("traverse") is None and handoff_control(heldout, "traverse") is None
    with pytest.raises(ValueError, match="last segment"):
        handoff_from(heldout, "traverse", bullet, snap)


def test_evaluate_handoff_fills_the_columns(run_dir, tmp_path):
    run_dir = Path(shutil.copytree(run_dir, tmp_path / "run"))
    segment = policy_segment(run_dir)
    args = ["evaluate", str(run_dir), "--heldout", "1", "--segments", segment, "--horizon",
            "0.6"]
    plain = CliRunner().invoke(main, args)
    assert plain.exit_code == 0, plain.output
    table = pl.read_parquet(run_dir / EVALUATE_DIR / EVALUATION_FILE)
    assert dict(table.schema) == SCHEMA
    assert table["handoff"].is_null().all() and table["handoff_control"].is_null().all()
    r = CliRunner().invoke(main, [*args, "--handoff"])
    assert r.exit_code == 0, r.output
    table = pl.read_parquet(run_dir / EVALUATE_DIR / EVALUATION_FILE)
    policies = table.filter(pl.col("role") != "replay")
    assert policies["handoff"].is_not_null().all()
    assert table.filter(pl.col("role") == "replay")["handoff"].is_null().all()
    # the control is one run per start and segment, on every row of it
    assert table["handoff_control"].n_unique() == 1
    assert table["handoff_control"].is_not_null().all() == (next_segment(segment) is not None)
    assert any(line.startswith("handoff (next segment's controller") for line in
               r.output.splitlines())

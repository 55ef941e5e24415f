"""--unseen: theta is also run from starts the learner never runs, reported beside the curve and
no part of the update."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.cli import main
from sas_pipe.refine import outputs as O
from sas_pipe.refine.loop import CurveSpec, RoundStore, run_curves
from sas_pipe.refine.store import FileRoundStore
from sas_pipe.testing.toy_tasks import STARTS, lq_episodes

from .conftest import HELDOUT
from .test_stage import _one_line_error

LEARN = 4       # the toy's first 4 starts are learned from, the other 4 unseen


def _spec(n_unseen: int) -> CurveSpec:
    return CurveSpec(("lq", "linear", "zero"), np.zeros((2, 1)), np.full((2, 1), 0.3), LEARN,
                     "d", 1.0, n_unseen)


def test_unseen_starts_are_reported_and_do_not_change_the_learning():
    seen = run_curves([_spec(0)], 5, 4, 2, 3, lq_episodes, RoundStore())[0]
    both = run_curves([_spec(len(STARTS) - LEARN)], 5, 4, 2, 3, lq_episodes, RoundStore())[0]
    for a, b in zip(seen, both):
        np.testing.assert_array_equal(a.theta, b.theta)
        np.testing.assert_array_equal(a.params, b.params)
        np.testing.assert_array_equal(a.eval_return, b.eval_return)
        assert len(a.unseen_return) == 0
        # an independent computation: the toy's reward of theta from STARTS[4:]
        x1 = (1.0 + b.theta[0, 0]) * STARTS[LEARN:] + b.theta[1, 0]
        np.testing.assert_allclose(b.unseen_return, np.exp(-x1 ** 2 / (2 * 0.3 ** 2)))
        np.testing.assert_array_equal(b.unseen_success, np.abs(x1) < 0.1)


def test_unseen_results_round_trip_through_the_store_and_resume(tmp_path):
    spec = _spec(2)
    unbroken = run_curves([spec], 3, 2, 2, 5, lq_episodes, RoundStore())[0]
    run_curves([spec], 1, 2, 2, 5, lq_episodes, FileRoundStore(tmp_path))
    calls = []

    def counted(reqs):
        calls.extend(reqs)
        return lq_episodes(reqs)

    resumed = run_curves([spec], 3, 2, 2, 5, counted, FileRoundStore(tmp_path))[0]
    assert {q.sample for q in calls if q.start >= LEARN} == {-2}   # only theta, unseen
    for a, b in zip(unbroken, resumed):
        np.testing.assert_array_equal(a.unseen_return, b.unseen_return)
        np.testing.assert_array_equal(a.unseen_success, b.unseen_success)
    # a stored round without the unseen runs is not reused by a curve that wants them
    store = FileRoundStore(tmp_path / "other")
    run_curves([dataclasses.replace(spec, n_unseen=0)], 1, 2, 2, 5, lq_episodes, store)
    calls.clear()
    run_curves([spec], 1, 2, 2, 5, counted, store)
    assert calls


def test_refine_cli_reports_the_unseen_start(run_copy):
    # the unseen log is a byte copy of the learning start, so theta's runs from it must give
    # the evaluation's numbers exactly
    logs = run_copy / "evaluate" / "logs"
    shutil.copy(logs / f"{HELDOUT}.mcap", logs / "demo-000099.mcap")
    result = CliRunner().invoke(main, [
        "refine", str(run_copy), "--segments", "turn", "--spaces", "chosen", "--from",
        "fitted", "--heldout", "1", "--unseen", "1", "--samples", "1", "--episodes", "1"])
    assert result.exit_code == 0, result.output
    curves = pl.read_parquet(run_copy / O.REFINE_DIR / O.CURVES_FILE)
    assert dict(curves.schema) == O.CURVES_SCHEMA and curves.height == 2
    assert (curves["n_unseen"] == 1).all() and (curves["n_eval"] == 1).all()
    assert curves["unseen_success_rate"].to_list() == curves["success_rate"].to_list()
    assert curves["unseen_mean_return"].to_list() == curves["mean_return"].to_list()
    manifest = json.loads((run_copy / "manifest.json").read_text())["stages"]["refine"]
    assert manifest["starts"] == [HELDOUT] and manifest["unseen_starts"] == ["demo-000099"]


@pytest.mark.parametrize("extra, needle", [
    (["--heldout", "0", "--unseen", "1"], "unseen"),
    (["--unseen", "-1"], "unseen"),
])
def test_bad_unseen_is_one_line_and_writes_nothing(selected_run, extra, needle):
    result = CliRunner().invoke(main, ["refine", str(selected_run), *extra])
    _one_line_error(result, needle)
    assert not (selected_run / O.REFINE_DIR).exists()

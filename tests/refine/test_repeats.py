"""--repeats: every parameter vector runs several times from every start, and the curve and the
update use the mean over the draws (a rollout that drives the base is a draw of its outcome)."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.cli import main
from sas_pipe.refine import outputs as O
from sas_pipe.refine.episode import REPEAT_JITTER, repeat_weights
from sas_pipe.refine.loop import CurveSpec, Result, RoundStore, run_curves
from sas_pipe.refine.store import FileRoundStore
from sas_pipe.testing.toy_tasks import STARTS, lq_episodes

from .test_stage import _one_line_error

OFFSETS = np.array([0.0, 0.07, -0.05])   # what draw d adds to the toy's outcome x1


def _x1(params: np.ndarray, start: int, draw: int) -> float:
    return (1.0 + params[0, 0]) * STARTS[start] + params[1, 0] + OFFSETS[draw]


def noisy_lq(requests):
    """The 1-D linear-Gaussian toy (sas_pipe.testing.toy_tasks.lq_episodes) whose outcome also
    moves by OFFSETS[draw]: a task where the draw changes the result, as the base's contact
    does in the simulator."""
    return [Result(abs(x) < 0.1, float(np.exp(-x ** 2 / (2 * 0.3 ** 2))), 0.0)
            for x in (_x1(q.params, q.start, q.draw) for q in requests)]


def _spec(repeats: int) -> CurveSpec:
    return CurveSpec(("lq", "linear", "zero"), np.zeros((2, 1)), np.full((2, 1), 0.3), 4,
                     "d", 1.0, 0, repeats)


def test_one_repeat_is_the_loop_as_before():
    calls = []

    def counted(reqs):
        calls.extend(reqs)
        return lq_episodes(reqs)

    default = CurveSpec(("lq", "linear", "zero"), np.zeros((2, 1)), np.full((2, 1), 0.3), 4,
                        "d")
    a = run_curves([default], 4, 3, 2, 1, lq_episodes, RoundStore())[0]
    b = run_curves([_spec(1)], 4, 3, 2, 1, counted, RoundStore())[0]
    assert {q.draw for q in calls} == {0}
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.theta, y.theta)
        np.testing.assert_array_equal(x.eval_return, y.eval_return)
        np.testing.assert_array_equal(x.returns, y.returns)


def test_evaluations_and_returns_are_means_over_starts_and_draws():
    rounds = run_curves([_spec(3)], 3, 2, 2, 7, noisy_lq, RoundStore())[0]
    for r in rounds:
        # start-major, one entry per (start, draw), each the toy's value computed directly
        x = np.array([_x1(r.theta, s, d) for s in range(4) for d in range(3)])
        np.testing.assert_allclose(r.eval_return, np.exp(-x ** 2 / (2 * 0.3 ** 2)))
        np.testing.assert_array_equal(r.eval_success, np.abs(x) < 0.1)
        for j, p in enumerate(r.params):
            xs = np.array([_x1(p, s, d) for s in range(4) for d in range(3)])
            np.testing.assert_allclose(r.returns[j], np.exp(-xs ** 2 / (2 * 0.3 ** 2)).mean())
            assert r.success[j] == pytest.approx(np.mean(np.abs(xs) < 0.1))


def test_rounds_stored_with_other_repeats_are_run_again(tmp_path):
    store = FileRoundStore(tmp_path)
    run_curves([_spec(1)], 1, 2, 2, 5, noisy_lq, store)
    calls = []

    def counted(reqs):
        calls.extend(reqs)
        return noisy_lq(reqs)

    again = run_curves([_spec(2)], 1, 2, 2, 5, counted, store)[0]
    assert {q.draw for q in calls} == {0, 1} and len(again[0].eval_success) == 8
    # and a resumed curve with repeats equals an unbroken one
    unbroken = run_curves([_spec(2)], 3, 2, 2, 5, noisy_lq, RoundStore())[0]
    resumed = run_curves([_spec(2)], 3, 2, 2, 5, noisy_lq, store)[0]
    for a, b in zip(unbroken, resumed):
        np.testing.assert_array_equal(a.theta, b.theta)
        np.testing.assert_array_equal(a.eval_return, b.eval_return)


def test_repeat_weights_are_the_weights_to_twelve_digits_and_fixed_per_seed():
    w = np.random.default_rng(3).standard_normal((5, 2))
    np.testing.assert_array_equal(repeat_weights(w, 0, 0), w)
    one, two = repeat_weights(w, 1, 0), repeat_weights(w, 2, 0)
    rel = np.abs(one / w - 1.0)
    assert 0 < rel.max() < 10 * REPEAT_JITTER
    assert not np.array_equal(one, two)
    np.testing.assert_array_equal(one, repeat_weights(w, 1, 0))
    assert not np.array_equal(one, repeat_weights(w, 1, 1))


def test_refine_cli_runs_each_vector_repeats_times(run_copy):
    result = CliRunner().invoke(main, [
        "refine", str(run_copy), "--segments", "turn", "--spaces", "chosen", "--from",
        "fitted", "--heldout", "1", "--repeats", "2", "--samples", "1", "--episodes", "2"])
    assert result.exit_code == 0, result.output
    curves = pl.read_parquet(run_copy / O.REFINE_DIR / O.CURVES_FILE).sort("batch")
    # one batch: 1 sample x 1 start x 2 draws = the 2 episodes of the budget
    assert curves.height == 2 and (curves["n_eval"] == 2).all()
    assert curves["episode"].to_list() == [0, 2]


@pytest.mark.parametrize("value", ["0", "-1", "1.5"])
def test_bad_repeats_is_one_line_and_writes_nothing(selected_run, value):
    result = CliRunner().invoke(main, ["refine", str(selected_run), "--repeats", value])
    _one_line_error(result, "repeats")
    assert not (selected_run / O.REFINE_DIR).exists()


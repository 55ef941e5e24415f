"""The exploration's success rule (`--explore-adapt`): sigma follows the share of samples that
beat theta, from the stored rounds only, and is off (PoWER's fixed sigma) at its default."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from sas_pipe.errors import ConfigError
from sas_pipe.refine.config import RefineConfig
from sas_pipe.refine.loop import CurveSpec, Round, RoundStore, round_sigma, run_curves
from sas_pipe.refine.store import FileRoundStore
from sas_pipe.testing.toy_tasks import STARTS, lq_episodes


def _round(index: int, sample_weights, eval_weight: float) -> Round:
    k = len(sample_weights)
    return Round(index, np.zeros((2, 1)), np.zeros(1, bool), np.zeros(1),
                 np.zeros((k, 2, 1)), np.zeros(k), np.zeros(k),
                 np.asarray(sample_weights, float), eval_weight)


def test_known_answer_of_the_rule():
    sigma0 = np.array([[0.2], [0.4]])
    none_better = _round(0, [1.0, 2.0, 3.0, 4.0], 5.0)      # p = 0
    all_better = _round(1, [6.0, 7.0, 8.0, 9.0], 5.0)       # p = 1
    one_of_four = _round(2, [6.0, 1.0, 1.0, 1.0], 5.0)      # p = 1/4
    tie = _round(3, [5.0, 5.0, 5.0, 5.0], 5.0)              # a tie is not better: p = 0
    eval_only = _round(4, [], 5.0)                          # the last round: no samples
    np.testing.assert_allclose(round_sigma(sigma0, [none_better], 2.0), sigma0 * 2 ** -0.25)
    np.testing.assert_allclose(round_sigma(sigma0, [all_better], 2.0), sigma0 * 2.0)
    np.testing.assert_allclose(round_sigma(sigma0, [one_of_four], 4.0),
                               sigma0 * 4.0 ** (0.05 / 0.8))
    np.testing.assert_allclose(round_sigma(sigma0, [tie, eval_only], 2.0), sigma0 * 2 ** -0.25)
    # the steps multiply: two failed batches, then one all better
    np.testing.assert_allclose(round_sigma(sigma0, [none_better, none_better, all_better], 2.0),
                               sigma0 * 2 ** 0.5)
    # off: sigma as given, whatever the rounds were
    np.testing.assert_array_equal(round_sigma(sigma0, [none_better, all_better], 1.0), sigma0)


def _specs(adapt: float) -> list[CurveSpec]:
    return [CurveSpec(("lq", "a", st), np.full((2, 1), x0), np.full((2, 1), 0.2), len(STARTS),
                      "d", adapt) for st, x0 in (("fitted", 0.0), ("zero", -0.5))]


def _sample_spread(rounds) -> list[float]:
    """Each explored round's RMS distance of its samples from its theta."""
    return [float(np.sqrt(np.mean((r.params - r.theta[None]) ** 2)))
            for r in rounds if len(r.params)]


def test_the_rule_scales_the_drawn_noise_and_off_keeps_the_published_loop():
    fixed = run_curves(_specs(1.0), 5, 4, 3, 7, lq_episodes, RoundStore())
    adapted = run_curves(_specs(3.0), 5, 4, 3, 7, lq_episodes, RoundStore())
    for rounds_fixed, rounds_adapted in zip(fixed, adapted):
        # the same standard normals, so each round's noise is the fixed one times the factor
        for j, (rf, ra) in enumerate(zip(rounds_fixed, rounds_adapted)):
            if not len(ra.params):
                continue
            factor = round_sigma(np.ones(1), rounds_adapted[:j], 3.0)[0]
            np.testing.assert_allclose(ra.params - ra.theta[None],
                                       factor * (rf.params - rf.theta[None]), atol=1e-12)
        assert _sample_spread(rounds_adapted) != pytest.approx(_sample_spread(rounds_fixed))
    # adapt = 1 is the loop without the rule: CurveSpec's default gives the same numbers
    plain = [dataclasses.replace(s, adapt=1.0) for s in _specs(3.0)]
    again = run_curves(plain, 5, 4, 3, 7, lq_episodes, RoundStore())
    for a, b in zip(fixed, again):
        np.testing.assert_array_equal(np.stack([r.theta for r in a]),
                                      np.stack([r.theta for r in b]))


def test_a_resumed_curve_explores_as_an_unbroken_one(tmp_path):
    unbroken = run_curves(_specs(3.0), 4, 3, 3, 7, lq_episodes, RoundStore())
    run_curves(_specs(3.0), 2, 3, 3, 7, lq_episodes, FileRoundStore(tmp_path))  # rounds 0..2
    resumed = run_curves(_specs(3.0), 4, 3, 3, 7, lq_episodes, FileRoundStore(tmp_path))
    for a, b in zip(unbroken, resumed):
        for ra, rb in zip(a, b):
            np.testing.assert_array_equal(ra.params, rb.params)
            np.testing.assert_array_equal(ra.theta, rb.theta)


@pytest.mark.parametrize("bad", [0.5, 0, -2, float("nan"), float("inf"), 101, True, "2"])
def test_a_bad_factor_is_refused(bad):
    with pytest.raises(ConfigError, match="explore_adapt"):
        RefineConfig(explore_adapt=bad)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_known_answer_of_the_elitist_search_with_the_rule(seed):
    # n_best = 1 keeps the best parameters run so far (a (1+K) evolution strategy); with the
    # rule it still finds the 1-D task's optimum theta = [-1, 0], and closer than with a fixed
    # sigma: over seeds 0-9 the largest error was 0.0013 with the rule and 0.052 without
    spec = dataclasses.replace(_specs(2.0)[0], theta0=np.zeros((2, 1)),
                               sigma=np.full((2, 1), 0.3))
    rounds = run_curves([spec], 40, 8, 1, seed, lq_episodes, RoundStore())[0]
    np.testing.assert_allclose(rounds[-1].theta.ravel(), [-1.0, 0.0], atol=0.005)
    assert rounds[-1].eval_return.mean() > 0.999
    # elitist: the evaluated return never falls from one batch to the next
    assert all(b.eval_weight >= a.eval_weight - 1e-12 for a, b in itertools.pairwise(rounds))

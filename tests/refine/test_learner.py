"""PoWER's update on exact data, and the learner on small problems with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.refine.learner import explore, goal_return, power_update, shifted_weight
from sas_pipe.refine.loop import CurveSpec, RoundStore, run_curves
from sas_pipe.testing.toy_tasks import STARTS, goal_episodes, lq_episodes


def test_power_update_is_the_weighted_mean_of_the_best_samples():
    theta = np.array([[1.0], [2.0]])
    params = np.array([[[2.0], [2.0]], [[0.0], [4.0]], [[9.0], [9.0]], [[1.0], [0.0]]])
    weights = np.array([3.0, 1.0, 0.0, 2.0])
    # n_best 2: samples 0 (w 3) and 3 (w 2); by hand: theta + (3 (p0 - theta) + 2 (p3 - theta))/5
    want = theta + (3 * (params[0] - theta) + 2 * (params[3] - theta)) / 5
    np.testing.assert_allclose(power_update(theta, params, weights, 2), want, rtol=0, atol=1e-15)
    # every sample: the zero-weight one does not count
    want_all = (3 * params[0] + params[1] + 2 * params[3]) / 6
    np.testing.assert_allclose(power_update(theta, params, weights, 10), want_all, atol=1e-15)


def test_power_update_without_a_positive_weight_keeps_theta():
    theta = np.ones((3, 2))
    out = power_update(theta, np.zeros((2, 3, 2)), [0.0, 0.0], 5)
    np.testing.assert_array_equal(out, theta)
    assert out is not theta
    with pytest.raises(ValueError):
        power_update(theta, np.zeros((1, 3, 2)), [-1.0], 1)


def test_reward_and_weight_of_the_segment_reward():
    assert goal_return(True, 12, 1000.0) == 988.0
    assert goal_return(False, 30, 1000.0) == -30.0
    assert shifted_weight(-30.0, -30.0) == 0.0       # failed, every step run: weight 0
    assert shifted_weight(988.0, -30.0) == 1018.0    # the goal and the 18 steps saved


def test_exploration_noise_has_the_asked_spread_per_column():
    theta = np.zeros((50, 2))
    eps = explore(theta, np.array([0.1, 2.0]), 400, np.random.default_rng(3))
    assert eps.shape == (400, 50, 2)
    np.testing.assert_allclose(eps.std(axis=(0, 1)), [0.1, 2.0], rtol=0.03)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_known_answer_linear_gaussian_control(seed):
    spec = CurveSpec(("lq", "linear", "zero"), np.zeros((2, 1)), np.full((2, 1), 0.3),
                     len(STARTS))
    rounds = run_curves([spec], 40, 8, 4, seed, lq_episodes, RoundStore())[0]
    np.testing.assert_allclose(rounds[-1].theta.ravel(), [-1.0, 0.0], atol=0.05)
    assert rounds[0].eval_return.mean() < 0.4 and rounds[-1].eval_return.mean() > 0.99
    assert rounds[-1].eval_success.all()


def test_refining_a_policy_that_always_succeeds_does_not_make_it_worse_on_average():
    theta0 = np.array([[-0.5], [0.0]])      # halves x every step: succeeds from every start
    first, last, s_last = [], [], []
    for seed in range(10):
        spec = CurveSpec(("goal", "linear", "fitted"), theta0, np.full((2, 1), 0.1),
                         len(STARTS))
        rounds = run_curves([spec], 5, 8, 6, seed, goal_episodes, RoundStore())[0]
        assert rounds[0].eval_success.all()
        first.append(rounds[0].eval_return.mean())
        last.append(rounds[-1].eval_return.mean())
        s_last.append(rounds[-1].eval_success.mean())
    assert np.mean(s_last) == 1.0
    assert np.mean(last) >= np.mean(first)


def test_a_single_positive_weight_gives_that_sample_bit_for_bit():
    # theta + (p - theta) is not p in floating point, and a rollout can turn on the last bit;
    # the update with one positive weight must be the sample that was run, exactly
    rng = np.random.default_rng(3)
    theta, p = rng.normal(size=(50, 2)), rng.normal(size=(3, 50, 2))
    assert (theta + (p[1] - theta) != p[1]).any()      # the rounding the update must avoid
    got = power_update(theta, p, [0.0, 5.0, 0.0], n_best=1)
    assert np.array_equal(got, p[1])
    assert np.array_equal(power_update(theta, p, [1.0, 5.0, 2.0], n_best=1), p[1])

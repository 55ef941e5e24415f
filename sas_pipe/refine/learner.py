"""PoWER's update (Kober and Peters, 2009/2011) for a linear policy, Gaussian exploration.

The policy is u = Phi(s) @ theta (theta: (n_basis, n_motor), the fit's own weights). An episode
runs with theta + eps, eps ~ N(0, diag(sigma^2)) drawn once per episode and held for all its
steps (exploration in parameter space: the same state gets the same perturbed action, so the
episode's return is a fair measure of one parameter vector). After each batch,

    theta <- theta + sum_k w_k (theta_k - theta) / sum_k w_k

over the `n_best` episodes k of highest weight w_k >= 0 (theta_k: the parameters episode k ran
with): the EM step for the reward-weighted likelihood of the explored parameters, with no
learning rate, each update a weighted average of parameters that were actually run.

The weight of a sample is its return minus the lowest return it could have had
(`shifted_weight`): PoWER treats returns as an improper probability and needs them >= 0, and a
fixed shift keeps that without a tuned temperature. With the segment's reward (-1 a step, the
goal reward at the goal) a sample that failed from every start weighs 0 and one that succeeded
weighs the goal reward plus the steps it saved. The update keeps the `n_best` samples of highest
weight from every batch so far (PoWER's importance sampler: good samples are not forgotten
because one batch was unlucky), with theta_k - theta taken against the current theta.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def explore(theta: np.ndarray, sigma: np.ndarray, k: int,
            rng: np.random.Generator) -> np.ndarray:
    """k perturbed copies of theta: (k, *theta.shape); sigma broadcasts against theta (one
    standard deviation per weight, or per motor column)."""
    theta = np.asarray(theta, float)
    noise = rng.standard_normal((k, *theta.shape))
    return theta[None] + noise * np.broadcast_to(np.asarray(sigma, float), theta.shape)[None]


def power_update(theta: np.ndarray, params: Sequence[np.ndarray] | np.ndarray,
                 weights: Sequence[float] | np.ndarray, n_best: int) -> np.ndarray:
    """One PoWER update of theta from the explored `params` (n, *theta.shape) and their weights
    (n,) >= 0: the weighted mean of (params - theta) over the n_best highest weights (ties: the
    earlier episode first). No positive weight among them: theta unchanged (a copy)."""
    theta = np.asarray(theta, float)
    w = np.asarray(weights, float)
    if w.size == 0:
        return theta.copy()
    if (w < 0).any() or not np.isfinite(w).all():
        raise ValueError("PoWER weights must be finite and >= 0")
    p = np.asarray(params, float).reshape(len(w), *theta.shape)
    best = np.argsort(-w, kind="stable")[:n_best]
    wb = w[best]
    total = wb.sum()
    if total <= 0:
        return theta.copy()
    positive = best[wb > 0]
    if len(positive) == 1:
        # the weighted mean of one vector is that vector, bit for bit: theta + (p - theta)
        # differs from p by rounding, and a rollout is sensitive to that (an approach sample's
        # mean return 276.7 became -119.3 when rerun 1.7e-18 away from its weights)
        return p[positive[0]].copy()
    step = np.tensordot(wb, p[best] - theta[None], axes=1) / total
    return theta + step


def goal_return(success: bool, steps: int, goal_reward: float) -> float:
    """The segment's return: -1 for every step run, plus the goal reward if the goal held."""
    return -float(steps) + (goal_reward if success else 0.0)


def shifted_weight(ret: float, floor: float) -> float:
    """PoWER's non-negative weight: the return minus the lowest return possible (`floor`)."""
    return max(0.0, float(ret) - float(floor))

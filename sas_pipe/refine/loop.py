"""The batch loop of every learning curve, independent of what runs an episode.

A curve (one segment, space and start) goes through rounds r = 0, 1, ..., batches. Round r
runs theta_r without noise from every start (the curve's point after r batches) and, while
r < batches, `batch_samples` explored parameter vectors theta_r + eps_k, each from every
start: a sample's return is its mean over the same fixed starts, so two samples (of this round
or an earlier one) are compared on the same task, not on one easier or harder start each
(with one start per sample the 1-D goal task of tests/refine/test_learner.py lost a third of
its successes: the update followed whichever start a sample happened to get).
theta_{r+1} is PoWER's update over every sample so far, theta_0..theta_r themselves included
(their noiseless runs are samples with eps = 0, so a batch whose every sample is worse than
theta_r pulls theta only part of the way towards them), the best `n_best` by weight
(`learner.power_update`: PoWER's importance sampler).

All curves advance one round at a time and the episodes of a round, over all curves, go to
`run_episodes` in one call (the stage hands them to the engine as tasks). A completed round is
stored (`RoundStore`) before the next starts, so a stopped run resumes at its first missing
round; the noise of round r depends only on the seed, the curve and r, so a resumed curve
equals an unbroken one.

With `repeats` R > 1 every parameter vector runs R times from every start (draws 0..R-1; what
a draw changes is the episode runner's business: the stage runs the weights times
(1 + 1e-12 z_draw), because a rollout that drives the base is a draw from a distribution of
outcomes, docs/refine.md), and a start's evaluation and a sample's return are means over the
draws as over the starts.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from sas_pipe.refine.learner import explore, power_update, shifted_weight


@dataclass(frozen=True)
class CurveSpec:
    """What a curve learns: its key (segment, space, start), initial weights (n_basis,
    n_motor), exploration standard deviation per weight (broadcast against theta), how many
    starts every parameter vector runs from, and a digest of everything its numbers depend on
    (a stored round with another digest is stale)."""

    key: tuple[str, str, str]
    theta0: np.ndarray
    sigma: np.ndarray
    n_starts: int
    digest: str = ""
    adapt: float = 1.0   # the success rule's factor (`round_sigma`); 1: sigma held fixed
    n_unseen: int = 0    # starts theta is also run from (indices n_starts..), never learned from
    repeats: int = 1     # runs of every parameter vector from every start (draws 0..repeats-1)


@dataclass(frozen=True)
class Request:
    """One episode: curve index, the weights to run, the start (index into the starts),
    which sample of the round it belongs to (-1: theta_r itself, no noise; -2: theta_r from an
    unseen start), and which of the CurveSpec's repeats it is."""

    curve: int
    params: np.ndarray
    start: int
    sample: int
    draw: int = 0


@dataclass(frozen=True)
class Result:
    """What an episode gave: the goal held, its return, and the lowest return it could have
    had (the stage: -max_steps, every step run and no goal), steps run."""

    success: bool
    ret: float
    floor: float = 0.0
    steps: int = 0


@dataclass
class Round:
    """A completed round of one curve."""

    index: int
    theta: np.ndarray                    # theta_r
    eval_success: np.ndarray             # (n_starts * repeats,) bool: theta_r from every
    eval_return: np.ndarray              # start and draw, start-major (n_starts * repeats,)
    params: np.ndarray                   # (k, *theta.shape) the explored samples (k may be 0)
    returns: np.ndarray                  # (k,) each sample's mean return over the starts
    success: np.ndarray                  # (k,) each sample's success rate over the starts
    weights: np.ndarray                  # (k,) PoWER's weights (learner.shifted_weight)
    eval_weight: float = 0.0             # theta_r's own weight, from eval_return
    # theta_r from the unseen starts (CurveSpec.n_unseen; empty without): reported only, no
    # part of the update
    unseen_success: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    unseen_return: np.ndarray = field(default_factory=lambda: np.zeros(0))


class RoundStore:
    """Where completed rounds are kept (the stage's is files; tests may use memory)."""

    def __init__(self) -> None:
        self._mem: dict[tuple[tuple[str, str, str], int], tuple[str, Round]] = {}

    def load(self, spec: CurveSpec, index: int) -> Round | None:
        got = self._mem.get((spec.key, index))
        return got[1] if got is not None and got[0] == spec.digest else None

    def save(self, spec: CurveSpec, rnd: Round) -> None:
        self._mem[(spec.key, rnd.index)] = (spec.digest, rnd)


def round_rng(seed: int, key: Sequence[str], index: int) -> np.random.Generator:
    """The generator of one round of one curve: depends on nothing else (resume-safe)."""
    tag = zlib.crc32("/".join(key).encode())
    return np.random.default_rng([seed, tag, index])


UNSEEN = -2            # Request.sample of theta_r's runs from the unseen starts
SUCCESS_TARGET = 0.2   # Rechenberg's 1/5: the share of samples that should beat theta


def round_sigma(sigma0: np.ndarray, rounds: Sequence[Round], adapt: float) -> np.ndarray:
    """The exploration scale of the round after `rounds`: the success rule of evolution
    strategies (Rechenberg's 1/5 rule, in the smooth form of Kern et al. 2004). After round j,
    p_j is the share of its samples whose weight beat theta_j's own, and

        sigma_{j+1} = sigma_j * adapt ** ((p_j - 1/5) / (1 - 1/5))

    so a batch whose every sample is worse shrinks sigma by adapt ** -1/4 and one whose every
    sample is better grows it by adapt. Why: a fixed sigma that breaks the policy from every
    start (grasp at --explore 0.2: every sample of 10 batches failed where theta succeeded)
    never yields a sample to learn from. Computed from the stored rounds only, so a resumed
    curve explores as an unbroken one; adapt = 1 holds sigma fixed (PoWER as published)."""
    return np.asarray(sigma0, float) * sigma_factor(rounds, adapt)


def sigma_factor(rounds: Sequence[Round], adapt: float) -> float:
    """round_sigma's factor on sigma0 after `rounds` (1.0 with adapt = 1 or no rounds)."""
    if adapt == 1.0:
        return 1.0
    log_step = 0.0
    for r in rounds:
        if len(r.weights):
            p = float(np.mean(r.weights > r.eval_weight))
            log_step += (p - SUCCESS_TARGET) / (1.0 - SUCCESS_TARGET)
    return float(adapt ** log_step)


def round_requests(spec: CurveSpec, curve: int, theta: np.ndarray, index: int, k: int,
                   seed: int, sigma: np.ndarray | None = None,
                   ) -> tuple[list[Request], np.ndarray]:
    """The episodes of round `index` (theta from every start, then k explored samples from
    every start, with exploration scale `sigma`, default the spec's) and the samples'
    parameters (k, *theta.shape)."""
    starts, draws = range(spec.n_starts), range(spec.repeats)
    out = [Request(curve, theta, s, -1, d) for s in starts for d in draws]
    out += [Request(curve, theta, spec.n_starts + u, UNSEEN, d)
            for u in range(spec.n_unseen) for d in draws]
    sigma = spec.sigma if sigma is None else sigma
    params = (explore(theta, sigma, k, round_rng(seed, spec.key, index)) if k
              else np.zeros((0, *np.shape(theta))))
    out += [Request(curve, params[j], s, j, d) for j in range(k) for s in starts for d in draws]
    return out, params


def next_theta(theta0: np.ndarray, rounds: Sequence[Round], n_best: int) -> np.ndarray:
    """theta after the rounds so far: PoWER from the last theta over every sample so far and
    every earlier theta (a sample with no noise), oldest first (ties keep the older)."""
    if not rounds:
        return np.asarray(theta0, float).copy()
    params, weights = [], []
    for r in rounds:
        params += [r.theta[None], r.params]
        weights += [np.array([r.eval_weight]), r.weights]
    return power_update(rounds[-1].theta, np.concatenate(params), np.concatenate(weights),
                        n_best)


def _round(index: int, theta: np.ndarray, params: np.ndarray,
           done: list[tuple[Request, Result]]) -> Round:
    ev = sorted(((q.start, q.draw), x) for q, x in done if q.sample == -1)
    unseen = sorted(((q.start, q.draw), x) for q, x in done if q.sample == UNSEEN)
    k = len(params)
    rets, succ, weights = np.zeros(k), np.zeros(k), np.zeros(k)
    for j in range(k):
        mine = [x for q, x in done if q.sample == j]
        rets[j] = np.mean([x.ret for x in mine])
        succ[j] = np.mean([x.success for x in mine])
        weights[j] = shifted_weight(rets[j], float(np.mean([x.floor for x in mine])))
    ev_ret = np.array([x.ret for _, x in ev], float)
    ev_weight = shifted_weight(float(ev_ret.mean()), float(np.mean([x.floor for _, x in ev])))
    return Round(index, theta, np.array([x.success for _, x in ev], bool), ev_ret, params,
                 rets, succ, weights, ev_weight,
                 np.array([x.success for _, x in unseen], bool),
                 np.array([x.ret for _, x in unseen], float))


def run_curves(specs: Sequence[CurveSpec], batches: int, batch_samples: int, n_best: int,
               seed: int, run_episodes: Callable[[list[Request]], list[Result]],
               store: RoundStore, on_round: Callable[[int, int], None] | None = None,
               ) -> list[list[Round]]:
    """Every curve's rounds 0..batches (stored ones reused, the missing ones run)."""
    rounds: list[list[Round]] = [[] for _ in specs]
    for i, spec in enumerate(specs):
        for r in range(batches + 1):
            got = store.load(spec, r)
            want_k = batch_samples if r < batches else 0
            if (got is None or len(got.weights) != want_k
                    or len(got.eval_success) != spec.n_starts * spec.repeats
                    or len(got.unseen_success) != spec.n_unseen * spec.repeats):
                break
            rounds[i].append(got)
    while True:
        todo = [i for i in range(len(specs)) if len(rounds[i]) <= batches]
        if not todo:
            return rounds
        requests: list[Request] = []
        plan: dict[int, tuple[int, np.ndarray, np.ndarray]] = {}
        for i in todo:
            r = len(rounds[i])
            theta = next_theta(specs[i].theta0, rounds[i], n_best)
            sigma = round_sigma(specs[i].sigma, rounds[i], specs[i].adapt)
            reqs, params = round_requests(specs[i], i, theta, r,
                                          batch_samples if r < batches else 0, seed, sigma)
            plan[i] = (r, theta, params)
            requests += reqs
        results = run_episodes(requests)
        by_curve: dict[int, list[tuple[Request, Result]]] = {i: [] for i in todo}
        for req, res in zip(requests, results, strict=True):
            by_curve[req.curve].append((req, res))
        for i in todo:
            r, theta, params = plan[i]
            rnd = _round(r, theta, params, by_curve[i])
            store.save(specs[i], rnd)
            rounds[i].append(rnd)
            if on_round is not None:
                on_round(i, r)

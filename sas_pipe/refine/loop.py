"""The batch loop of every learning curve, independent of what runs an episode.

A curve (one segment, space and start) goes through rounds r = 0, 1, ..., batches: round r
evaluates theta_r from every evaluation start without noise (the curve's point at episode
r x batch_episodes) and, while r < batches, runs batch_episodes explored episodes from
theta_r; theta_{r+1} is PoWER's update over every explored episode so far. All curves advance
one round at a time and the episodes of a round, over all curves, go to `run_episodes` in one
call (the stage hands them to the engine as tasks). A completed round is stored (`RoundStore`)
before the next starts, so a stopped run resumes at its first missing round; the noise of
round r depends only on the seed, the curve and r, so a resumed curve equals an unbroken one.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from sas_pipe.refine.learner import explore, power_update


@dataclass(frozen=True)
class CurveSpec:
    """What a curve learns: its key (segment, space, start), initial weights (n_basis,
    n_motor), exploration standard deviation per weight (broadcast against theta), how many
    starts it trains and evaluates on, and a digest of everything its numbers depend on (a
    stored round with another digest is stale)."""

    key: tuple[str, str, str]
    theta0: np.ndarray
    sigma: np.ndarray
    n_train_starts: int
    n_eval_starts: int
    digest: str = ""


@dataclass(frozen=True)
class Request:
    """One episode: curve index, the weights to run, the start (index into the curve's starts),
    and whether it explores (False: an evaluation of theta_r)."""

    curve: int
    params: np.ndarray
    start: int
    explored: bool


@dataclass(frozen=True)
class Result:
    """What an episode gave: the goal held, its return, its PoWER weight (>= 0), steps run."""

    success: bool
    ret: float
    weight: float
    steps: int = 0


@dataclass
class Round:
    """A completed round of one curve."""

    index: int
    theta: np.ndarray                    # theta_r
    eval_success: np.ndarray             # (n_eval,) bool
    eval_return: np.ndarray              # (n_eval,)
    params: np.ndarray                   # (k, *theta.shape) the explored weights (k may be 0)
    weights: np.ndarray                  # (k,)
    success: np.ndarray                  # (k,) bool
    returns: np.ndarray                  # (k,)
    starts: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # (k,)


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


def round_requests(spec: CurveSpec, curve: int, theta: np.ndarray, index: int, k: int,
                   seed: int) -> list[Request]:
    """The episodes of round `index`: evaluations of theta from every evaluation start, then k
    explored ones; the explored episodes take the training starts in turn (a permutation per
    pass, from the round's generator), so every start is used equally often."""
    out = [Request(curve, theta, s, False) for s in range(spec.n_eval_starts)]
    if k:
        rng = round_rng(seed, spec.key, index)
        params = explore(theta, spec.sigma, k, rng)
        first = index * k
        starts = [_start_of(spec, seed, first + j) for j in range(k)]
        out += [Request(curve, params[j], starts[j], True) for j in range(k)]
    return out


def _start_of(spec: CurveSpec, seed: int, episode: int) -> int:
    """The training start of explored episode `episode` (0-based over the whole curve)."""
    n = spec.n_train_starts
    perm = np.random.default_rng([seed, zlib.crc32("/".join(spec.key).encode()),
                                  10**6 + episode // n]).permutation(n)
    return int(perm[episode % n])


def next_theta(theta0: np.ndarray, rounds: Sequence[Round], n_best: int) -> np.ndarray:
    """theta after the rounds so far: PoWER from theta_r over every explored episode of rounds
    0..r (the importance sampler's pool)."""
    if not rounds:
        return np.asarray(theta0, float).copy()
    last = rounds[-1]
    params = [r.params for r in rounds if len(r.weights)]
    if not params:
        return last.theta.copy()
    return power_update(last.theta, np.concatenate(params),
                        np.concatenate([r.weights for r in rounds]), n_best)


def run_curves(specs: Sequence[CurveSpec], batches: int, batch_episodes: int, n_best: int,
               seed: int, run_episodes: Callable[[list[Request]], list[Result]],
               store: RoundStore, on_round: Callable[[int, int], None] | None = None,
               ) -> list[list[Round]]:
    """Every curve's rounds 0..batches (stored ones reused, the missing ones run)."""
    rounds: list[list[Round]] = [[] for _ in specs]
    for i, spec in enumerate(specs):
        for r in range(batches + 1):
            got = store.load(spec, r)
            want_k = batch_episodes if r < batches else 0
            if got is None or len(got.weights) != want_k:
                break
            rounds[i].append(got)
    while True:
        todo = [i for i in range(len(specs)) if len(rounds[i]) <= batches]
        if not todo:
            return rounds
        requests: list[Request] = []
        plan: dict[int, tuple[int, np.ndarray]] = {}
        for i in todo:
            r = len(rounds[i])
            theta = next_theta(specs[i].theta0, rounds[i], n_best)
            plan[i] = (r, theta)
            requests += round_requests(specs[i], i, theta, r,
                                       batch_episodes if r < batches else 0, seed)
        results = run_episodes(requests)
        by_curve: dict[int, list[tuple[Request, Result]]] = {i: [] for i in todo}
        for req, res in zip(requests, results, strict=True):
            by_curve[req.curve].append((req, res))
        for i in todo:
            r, theta = plan[i]
            ev = [res for req, res in by_curve[i] if not req.explored]
            ex = [(req, res) for req, res in by_curve[i] if req.explored]
            rnd = Round(
                r, theta, np.array([x.success for x in ev], bool),
                np.array([x.ret for x in ev], float),
                (np.stack([q.params for q, _ in ex]) if ex
                 else np.zeros((0, *np.shape(theta)))),
                np.array([x.weight for _, x in ex], float),
                np.array([x.success for _, x in ex], bool),
                np.array([x.ret for _, x in ex], float),
                np.array([q.start for q, _ in ex], np.int64))
            store.save(specs[i], rnd)
            rounds[i].append(rnd)
            if on_round is not None:
                on_round(i, r)

"""One episode in the simulator: evaluate's rollout of a policy with given weights.

The engine's work item. The weights (theta, or theta + the episode's exploration noise) go in
as a copy of the space's `Fit` with `w_policy` replaced, and evaluate's `rollout` runs it from
the held-out demonstration's saved segment start exactly as evaluate runs a fitted policy
(restore, online features, actuator, goal test, horizon); nothing of the rollout is copied here.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sas_pipe.artifacts.selection import Fit


@dataclass(frozen=True)
class EpisodeTask:
    log: str               # the held-out log whose segment start the episode starts from
    segment: str
    fit: Fit               # the space's fit; its w_policy is ignored (weights below)
    weights: np.ndarray    # (n_basis, n_motor) the policy's weights for this episode
    horizon_factor: float
    # a skill of the phase level (`segment` is its name): its phases; the episode starts at
    # its first step in the log, as evaluate's rollout of it (closedloop/phases.skill_start)
    phases: tuple[str, ...] | None = None


@dataclass(frozen=True)
class EpisodeOutcome:
    success: bool
    steps: int
    max_steps: int
    residual: float
    wall_s: float


@functools.lru_cache(maxsize=4)
def _load(log_path: str):
    """A log's start states and demonstrated track, cached per worker (a round's episodes are
    sorted by log, so consecutive tasks share one)."""
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.startstate import read_demo_log

    log = read_demo_log(log_path)
    n = max(s.last_step for s in log.spans.values()) + 1
    return log, read_track(log.path, log.record_config().control_rate_hz, n, log.robot)


def run_episode(task: EpisodeTask) -> EpisodeOutcome:
    """Run one episode (a top-level function: the engine's task)."""
    from sas_pipe.closedloop.rollout import rollout

    t0 = time.perf_counter()
    log, track = _load(str(Path(task.log)))
    fit = dataclasses.replace(task.fit, w_policy=np.asarray(task.weights, np.float64))
    if task.phases is None:
        res = rollout(log, track, task.segment, fit, horizon_factor=task.horizon_factor)
    else:
        from sas_pipe.closedloop.phases import skill_start

        at = skill_start(log, task.phases)
        res = rollout(log, track, at.segment, fit, horizon_factor=task.horizon_factor,
                      start_step=at.first_step, n_steps=at.n_steps,
                      goal=log.robot.goal(task.phases[-1]))
    return EpisodeOutcome(bool(res.success), int(res.steps), int(res.max_steps),
                          float(res.residual), time.perf_counter() - t0)


REPEAT_JITTER = 1e-12   # relative change of the weights that makes a repeat another draw


def repeat_weights(weights: np.ndarray, draw: int, seed: int) -> np.ndarray:
    """The weights of repeat `draw` of a parameter vector: unchanged for draw 0, else times
    (1 + REPEAT_JITTER z) with z ~ N(0, 1) per weight from (seed, draw) alone, so a resumed
    or repeated run gives the same draws. 1e-12 leaves the policy the same to 12 digits; the
    base's contact dynamics make the rollout another draw of its outcome (docs/refine.md:
    studies/rollout_divergence)."""
    w = np.asarray(weights, np.float64)
    if draw == 0:
        return w
    z = np.random.default_rng([seed, 0x5EED, draw]).standard_normal(w.shape)
    return w * (1.0 + REPEAT_JITTER * z)


def run_in_log_order(tasks: list[EpisodeTask], engine, label: str = "") -> list:
    """Run episode tasks through the engine sorted by log, so each worker's log cache
    (`_load`) hits, and give their outcomes (engine `Outcome`s) back in the tasks' order."""
    from sas_pipe.engine import run_tasks

    order = sorted(range(len(tasks)), key=lambda i: tasks[i].log)
    outs = run_tasks(run_episode, [tasks[i] for i in order], engine, label)
    back: list = [None] * len(tasks)
    for i, out in zip(order, outs):
        back[i] = out
    return back

"""Episode functions with known answers for the refine loop (sas_pipe.refine.loop): the
tests check the learner on them, studies/refine_start_sharing measures with them.

Each takes a list of `Request`s (params: a (2, 1) linear policy theta . [x, 1]; start: an index
into STARTS) and returns one `Result` per request, as the simulator's episodes do.
"""

from __future__ import annotations

import numpy as np

from sas_pipe.refine.learner import goal_return
from sas_pipe.refine.loop import Result

STARTS = np.linspace(-1.0, 1.0, 8)
HORIZON = 20


def lq_episodes(requests):
    """1-D linear-Gaussian control, one step: x1 = x0 + u, u = theta . [x0, 1], reward
    exp(-x1^2 / (2 0.3^2)) >= 0 (lowest possible 0). Optimum theta = [-1, 0] (x1 = 0 from every
    start)."""
    out = []
    for q in requests:
        x0 = STARTS[q.start]
        x1 = (1.0 + q.params[0, 0]) * x0 + q.params[1, 0]
        out.append(Result(abs(x1) < 0.1, float(np.exp(-x1 ** 2 / (2 * 0.3 ** 2))), 0.0))
    return out


def goal_episodes(requests):
    """A 1-D reaching task with the segment's reward: x_{t+1} = x_t + theta . [x_t, 1], the goal
    |x| < 0.05, -1 a step, +1000 at the goal, at most HORIZON steps."""
    out = []
    for q in requests:
        x, steps, ok = 2.0 * STARTS[q.start], HORIZON, False
        for i in range(HORIZON):
            if abs(x) < 0.05:
                ok, steps = True, i + 1
                break
            x = x + q.params[0, 0] * x + q.params[1, 0]
        out.append(Result(ok, goal_return(ok, steps, 1000.0), -HORIZON, steps))
    return out

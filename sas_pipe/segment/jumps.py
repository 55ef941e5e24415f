"""Where a logged command level jumps: a change of the command's law in one step.

A state-feedback law u = f(x) that stays one law keeps u continuous while the state moves
continuously; a new controller, a new set-point, or a branch of a piecewise law with a
discontinuity (a minimum turn rate left, a clip whose other side is far) moves u in one step.
`command_jumps` finds those steps from the levels alone, the way merge's `cut_jumps` measures
a cut: at every step, each level's straight-line fits to the `window` steps before and the
`window` after, extrapolated to the step, and their difference over its standard error (the
residuals' sd, floored at the known noise sd). A run of steps over the threshold is one jump,
at its largest value. A kink (a clip entered continuously) or a smooth curve stays under it;
so does a level that flickers between two branches step by step (the flicker inflates the
residuals' sd around it): not found.

It reads no segmentation: benchmarks/segment.py scores detections against it, beside the
demonstrator's phase changes and saturation switches (docs/segment.md).
"""

from __future__ import annotations

import numpy as np

from sas_pipe.segment.merge import JUMP_WINDOW, _line_at


def jump_z(levels: np.ndarray, noise_sd: np.ndarray | float,
           window: int = JUMP_WINDOW) -> np.ndarray:
    """(steps, levels): each level's jump z between step c - 1 and step c (0 where fewer than
    3 steps lie on either side). `noise_sd`: the floor of each level's noise sd (a scalar or one
    per column)."""
    y = np.asarray(levels, dtype=np.float64)
    if y.ndim != 2:
        raise ValueError(f"levels must be (steps, levels), got shape {y.shape}")
    n, k = y.shape
    floor = np.broadcast_to(np.asarray(noise_sd, dtype=np.float64), (k,))
    if not np.all(floor > 0):
        raise ValueError("noise_sd must be positive")
    out = np.zeros((n, k))
    for c in range(3, n - 2):
        kl, kr = min(window, c), min(window, n - c)
        left, right = y[c - kl:c], y[c:c + kr]
        (vl, rl, wl), (vr, rr, wr) = _line_at(left, kl - 0.5), _line_at(right, -0.5)
        res = np.concatenate([rl, rr])
        sd = np.maximum(floor, np.sqrt((res * res).sum(axis=0) / max(kl + kr - 4, 1)))
        out[c] = (vr - vl) / (sd * np.sqrt(wl + wr))
    return out


def command_jumps(levels: np.ndarray, noise_sd: np.ndarray | float, z: float = 5.0,
                  window: int = JUMP_WINDOW, gap: int = 2) -> list[int]:
    """The steps at which some level jumps by more than `z` standard errors (`jump_z`). The
    steps over it that lie at most `gap` apart make one run: one jump shows over a few steps
    (the windows around it hold it), given at the run's largest |z|. Two jumps more than
    `gap` steps apart are two (a branch entered and left a few steps later)."""
    if z <= 0:
        raise ValueError(f"z must be positive, got {z}")
    zz = np.abs(jump_z(levels, noise_sd, window)).max(axis=1, initial=0.0)
    over = np.flatnonzero(zz > z)
    runs: list[list[int]] = []
    for s in over:
        if runs and s - runs[-1][-1] <= gap:
            runs[-1].append(int(s))
        else:
            runs.append([int(s)])
    return [max(r, key=lambda i: zz[i]) for r in runs]

"""The learned switch (`evaluate --chain --termination learned`): skill k hands over to skill
k+1 when a classifier of the robot's own features says the state is one skill k+1 starts from.

After CST's initiation sets (Konidaris et al.): a skill's initiation set is learned from the
states it was started in. Per consecutive pair (k, k+1), from the training feature tables:
positives are the states in which the demonstrations started skill k+1 (the row of its first
step in each table), negatives the states inside skill k before its last step (its last
state is the step before the positive, nearly the same state: it is in neither class). The
features are the chosen space's of skill k+1 (its fit's state columns), each standardised by
the training rows' mean and standard deviation (a missing sensor reading: the mean, 0). The
classifier is L2-regularised logistic regression (Newton's method with a line search, `L2` on
the weights, not the bias), the two classes weighted equally whatever their counts (one positive per
demonstration against hundreds of negatives); it fires at probability > 0.5.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import polars as pl

L2 = 1e-2          # the weights' penalty, on standardised features
NEWTON_STEPS = 50


@dataclass(frozen=True)
class InitiationClassifier:
    """P(the state is one `skill` starts from | the features `columns`)."""

    skill: str            # the skill it hands over to
    after: str            # the skill it ends
    columns: tuple[str, ...]
    mean: tuple[float, ...]
    std: tuple[float, ...]
    w: tuple[float, ...]
    b: float
    n_pos: int
    n_neg: int
    train_balanced_acc: float

    def prob(self, x: np.ndarray) -> np.ndarray:
        """(n,) probabilities of rows x (n, len(columns)); NaN: the mean."""
        z = (np.asarray(x, float) - np.array(self.mean)) / np.array(self.std)
        z = np.where(np.isnan(z), 0.0, z)
        return 0.5 * (1.0 + np.tanh(0.5 * (z @ np.array(self.w) + self.b)))

    def __call__(self, phi: dict) -> bool:
        x = np.array([[np.nan if phi[c] is None else phi[c] for c in self.columns]])
        return bool(self.prob(x)[0] > 0.5)

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def logistic(z: np.ndarray, y: np.ndarray, weight: np.ndarray, l2: float = L2
             ) -> tuple[np.ndarray, float]:
    """Weighted L2-regularised logistic regression by Newton's method with a backtracking
    line search on the penalised loss (a full Newton step diverges on separable data):
    (w, b)."""
    n, d = z.shape
    X = np.hstack([z, np.ones((n, 1))])
    theta = np.zeros(d + 1)
    reg = np.full(d + 1, l2)
    reg[-1] = 0.0

    def loss(t: np.ndarray) -> float:
        s = X @ t
        return float(np.sum(weight * (np.logaddexp(0.0, s) - y * s)) + 0.5 * reg @ (t * t))

    f = loss(theta)
    for _ in range(NEWTON_STEPS):
        p = 0.5 * (1.0 + np.tanh(0.5 * (X @ theta)))   # the logistic, without overflow
        grad = X.T @ (weight * (p - y)) + reg * theta
        hess = (X * (weight * p * (1 - p))[:, None]).T @ X + np.diag(reg) + 1e-9 * np.eye(d + 1)
        delta = np.linalg.solve(hess, grad)
        step = 1.0
        while step > 1e-6 and loss(theta - step * delta) > f:
            step /= 2
        theta = theta - step * delta
        f_new = loss(theta)
        if f - f_new < 1e-10 * max(1.0, abs(f)):
            break
        f = f_new
    return theta[:-1], float(theta[-1])


def pair_rows(tables: Sequence[pl.DataFrame], after: str, skill: str, columns: Sequence[str]
              ) -> tuple[np.ndarray, np.ndarray]:
    """(x, y): the negatives (rows of `after` but its last) and positives (the first row of
    `skill`) of every table (each one demonstration, with `segment` and `step` columns)."""
    xs, ys = [], []
    for t in tables:
        t = t.sort("step")
        inside = t.filter(pl.col("segment") == after)
        nxt = t.filter(pl.col("segment") == skill)
        if inside.height == 0 or nxt.height == 0:
            continue
        neg = inside.head(inside.height - 1)
        for frame, label in ((neg, 0.0), (nxt.head(1), 1.0)):
            if frame.height:
                xs.append(frame.select(columns).to_numpy().astype(float))
                ys.append(np.full(frame.height, label))
    if not xs:
        return np.zeros((0, len(columns))), np.zeros(0)
    return np.vstack(xs), np.concatenate(ys)


def fit_classifier(tables: Sequence[pl.DataFrame], after: str, skill: str,
                   columns: Sequence[str]) -> InitiationClassifier:
    """The initiation classifier of `skill`, ending `after` (module docstring); ValueError
    when the tables hold no positive or no negative."""
    x, y = pair_rows(tables, after, skill, columns)
    n_pos, n_neg = int(y.sum()), int(len(y) - y.sum())
    if n_pos == 0 or n_neg == 0:
        raise ValueError(f"no {'start of ' + skill if n_pos == 0 else 'state inside ' + after} "
                         "in the training tables: cannot learn the switch")
    mean = np.nanmean(x, axis=0)
    mean = np.where(np.isnan(mean), 0.0, mean)
    std = np.nanstd(x, axis=0)
    std = np.where(~(std > 1e-12), 1.0, std)
    z = np.where(np.isnan(x), 0.0, (x - mean) / std)
    weight = np.where(y > 0, 0.5 / n_pos, 0.5 / n_neg) * len(y)
    w, b = logistic(z, y, weight)
    p = 0.5 * (1.0 + np.tanh(0.5 * (z @ w + b)))
    tpr = float(np.mean(p[y > 0] > 0.5))
    tnr = float(np.mean(p[y == 0] <= 0.5))
    return InitiationClassifier(skill, after, tuple(columns), tuple(map(float, mean)),
                                tuple(map(float, std)), tuple(map(float, w)), b, n_pos, n_neg,
                                (tpr + tnr) / 2)

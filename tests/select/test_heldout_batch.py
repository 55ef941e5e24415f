"""The held-out policy errors of every fold at once (criteria._policy_folds_errors) against
the fold-by-fold computation it replaces (`_policy_grid_errors` per fold): the same bits."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.model.criteria import _policy_folds_errors, _policy_grid_errors
from sas_pipe.model.stats import Stats, fold_supports

GRID = (0.0, 1e-8, 1e-4, 1e-2, 0.1)


def _spd(rng, q: int, dead: tuple[int, ...] = ()) -> np.ndarray:
    X = rng.normal(size=(3 * q, q))
    X[:, list(dead)] = 0.0
    return X.T @ X


def _fold(rng, p: int, m: int, p_policy: int | None, dead: tuple[int, ...] = (),
          dead_policy: tuple[int, ...] = ()) -> Stats:
    s = Stats.zeros(p, m, p_policy)
    s.A, s.b, s.c, s.d = _spd(rng, p, dead), rng.normal(size=p), rng.normal(size=(p, m)), \
        rng.uniform(1, 2, m)
    for j in dead:
        s.b[j] = 0.0
        s.c[j] = 0.0
    q = p_policy or p
    s.Ap, s.cp, s.dp = _spd(rng, q, dead_policy or dead), rng.normal(size=(q, m)), \
        rng.uniform(1, 2, m)
    for j in dead_policy or dead:
        s.cp[j] = 0.0
    s.n, s.n_demos = 10, 1
    return s


def _total(folds: list[Stats]) -> Stats:
    t = folds[0].zeros_like()
    for f in folds:
        t.add(f)
    return t


def _one_by_one(folds, total, supports, use, n):
    out = []
    for i in use:
        held = folds[i].policy_restricted(*supports[i])
        Ap, cp, _ = total.policy_restricted(*supports[i])
        out.append(_policy_grid_errors(Ap - held[0], cp - held[1], held, GRID, n))
    return out


@pytest.mark.parametrize("own", [True, False])
def test_every_fold_at_once_gives_the_same_bits(rng, own):
    # fold 3 alone reaches function 4 (value) and 2 (policy): its support differs
    p, m, pp = 8, 3, (5 if own else None)
    folds = [_fold(rng, p, m, pp, dead=(4,), dead_policy=(2,) if own else ())
             for _ in range(5)]
    folds[3] = _fold(rng, p, m, pp)
    total = _total(folds)
    supports = fold_supports(folds)
    use = list(range(5))
    got = _policy_folds_errors(folds, total, supports, use, GRID, p)
    want = _one_by_one(folds, total, supports, use, p)
    assert len({s[1].tobytes() if own else s[0].tobytes() for s in supports}) == 2
    for g, w in zip(got, want):
        assert g.tobytes() == w.tobytes()


def test_a_singular_system_falls_back_fold_by_fold(rng):
    # ridge 0 on a policy function no fold reaches with a non-zero diagonal: singular
    p, m, pp = 6, 2, 4
    folds = [_fold(rng, p, m, pp) for _ in range(3)]
    for f in folds:
        f.Ap[1, :] = f.Ap[:, 1] = 0.0
        f.cp[1] = 0.0
    total = _total(folds)
    supports = [(np.arange(p), np.arange(pp)) for _ in folds]   # keeps the dead function
    got = _policy_folds_errors(folds, total, supports, [0, 1, 2], GRID, None)
    want = _one_by_one(folds, total, supports, [0, 1, 2], None)
    for g, w in zip(got, want):
        assert g.tobytes() == w.tobytes()

"""Statistics packed to the functions their samples reach (model/packed.py): made, summed and
packed without the full arrays, the same bits as full arrays summed and packed."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.model.basis import Basis
from sas_pipe.model.packed import Packed, add_packed, pack, repack
from sas_pipe.model.stats import PolicyBand, Stats, batch_stats, batch_stats_live, sequential_stats

RHO = 0.95
FIELDS = ("A", "b", "z", "c", "d", "Ap", "cp", "dp")


def bits_equal(x: Stats, y: Stats) -> bool:
    for k in FIELDS:
        u, v = getattr(x, k), getattr(y, k)
        if (u is None) != (v is None):
            return False
        if u is not None and (u.shape != v.shape or u.tobytes() != v.tobytes()):
            return False
    return ((x.q, x.y, x.sw, x.n, x.n_demos, x.own_policy_basis)
            == (y.q, y.y, y.sw, y.n, y.n_demos, y.own_policy_basis))


def walk(rng, T: int, start: float) -> np.ndarray:
    """A smooth walk over part of each variable's range: it reaches few functions."""
    return np.clip(start + np.cumsum(rng.normal(0, 0.01, (T, 3)), axis=0), 0.0, 1.0)


NAMES = ["s.x.a", "s.x.b", "s.x.c"]
BASIS = Basis.rbf(NAMES, {c: (0.0, 1.0) for c in NAMES}, n_rbf=90)


@pytest.mark.parametrize("weighting", ["rho", "uniform"])
@pytest.mark.parametrize("own_policy", [False, True])
def test_packed_statistics_are_the_full_ones_and_equal_the_literal_loop(rng, weighting,
                                                                         own_policy):
    """batch_stats_live's arrays over its functions are batch_stats' "live" ones there (the
    same bits) and zero elsewhere, and match the literal Fig. 2 loop (an independent
    computation)."""
    X = walk(rng, 70, 0.3)
    a, r = rng.normal(size=(70, 2)), rng.normal(size=70)
    cols, vals = BASIS.band(X)
    lin = Basis.linear(BASIS.columns)
    pb = PolicyBand(*lin.band(X), lin.n_basis, "dense") if own_policy else None
    full = batch_stats(cols, vals, BASIS.n_basis, a, r, RHO, "live", weighting, pb)
    s, idx = batch_stats_live(cols, vals, BASIS.n_basis, a, r, RHO, weighting, pb)
    assert len(idx) < BASIS.n_basis // 2 and s.A.shape == (len(idx), len(idx))
    assert bits_equal(Packed(s, idx, BASIS.n_basis).unpacked(), full)
    seq = sequential_stats(BASIS.dense(X), a, r, RHO,
                           None if pb is None else lin.dense(X))
    np.testing.assert_allclose(full.A, seq.A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(full.b, seq.b, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(full.c, seq.c, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("weighting", ["rho", "uniform"])
@pytest.mark.parametrize("own_policy", [False, True])
def test_packed_sums_are_the_full_sums_packed(rng, weighting, own_policy):
    """Demonstrations reaching overlapping, nested and disjoint functions (the sum adds in
    place when a demonstration's functions are among the sum's, and widens it otherwise):
    their packed sum (add_packed) and its repack are pack() of the full arrays' sum, bit for
    bit, a policy in its own basis included."""
    p = BASIS.n_basis
    lin = Basis.linear(BASIS.columns)
    demos = []
    for start, T in ((0.3, 60), (0.32, 40), (0.7, 50), (0.31, 10), (0.69, 12)):
        X = walk(rng, T, start)
        cols, vals = BASIS.band(X)
        a, r = rng.normal(size=(T, 2)), rng.normal(size=T)
        pb = PolicyBand(*lin.band(X), lin.n_basis, "dense") if own_policy else None
        demos.append(batch_stats_live(cols, vals, p, a, r, RHO, weighting, pb))
    # both of add_packed's ways are taken: some demonstration's functions are among the sum's
    reached = [set(idx.tolist()) for _, idx in demos]
    assert any(reached[k] <= set().union(*reached[:k]) for k in range(1, len(reached)))
    assert any(not reached[k] <= set().union(*reached[:k]) for k in range(1, len(reached)))
    total_full = None
    total = None
    for s, idx in demos:
        full = Packed(s, idx, p).unpacked()
        total_full = full.copy() if total_full is None else total_full.add(full)
        part = Packed(s.copy(), idx, p)
        total = part if total is None else add_packed(total, part)
        assert bits_equal(total.unpacked(), total_full)
        want, got = pack(total_full), repack(total)
        assert (want.live is None) == (got.live is None)
        assert want.live is None or np.array_equal(want.live, got.live)
        assert bits_equal(got.stats, want.stats)


def test_a_negative_zero_outside_the_reached_functions_sends_them_whole():
    """repack, like pack, keeps statistics whole when an entry outside the functions with a
    non-zero diagonal is not +0.0 (restoring it would lose the sign)."""
    s = Stats.zeros(4, 1)
    s.A[np.ix_([0, 2], [0, 2])] = [[2.0, 0.5], [0.5, 1.0]]
    s.A[1, 1] = 0.0
    s.b[[0, 1, 2]] = [1.0, -0.0, 3.0]
    compact = Stats(s.A[np.ix_([0, 1, 2], [0, 1, 2])].copy(), s.b[[0, 1, 2]].copy(),
                    s.z[[0, 1, 2]].copy(), s.c[[0, 1, 2]].copy(), s.d.copy())
    got, want = repack(Packed(compact, np.array([0, 1, 2]), 4)), pack(s)
    assert got.live is None and want.live is None
    assert bits_equal(got.stats, want.stats)
    s.b[1] = 0.0
    compact.b[1] = 0.0
    got, want = repack(Packed(compact, np.array([0, 1, 2]), 4)), pack(s)
    assert got.live.tolist() == want.live.tolist() == [0, 2]
    assert bits_equal(got.stats, want.stats)


def test_a_sum_past_half_the_basis_takes_every_function_with_the_same_bits(rng):
    """Once the union of the reached functions passes half the basis the packed sum holds all
    of them (add_packed's widening), and later sums add in place: still the full sums' bits,
    and repack still packs to the reached functions alone."""
    p = BASIS.n_basis
    sweep = np.repeat(np.linspace(0.0, 1.0, 40)[:, None], 3, axis=1)   # every function of a
    sweep[:, 2] = 0.5                                                  # and b, one spot of c
    parts = [walk(rng, 50, 0.3), sweep, walk(rng, 30, 0.6)]
    total_full, total = None, None
    for X in parts:
        cols, vals = BASIS.band(X)
        a, r = rng.normal(size=(len(X), 2)), rng.normal(size=len(X))
        s, idx = batch_stats_live(cols, vals, p, a, r, RHO)
        full = Packed(s, idx, p).unpacked()
        total_full = full.copy() if total_full is None else total_full.add(full)
        part = Packed(s.copy(), idx, p)
        total = part if total is None else add_packed(total, part)
        assert bits_equal(total.unpacked(), total_full)
    assert total.live is not None and len(total.live) == p      # widened to every function
    want, got = pack(total_full), repack(total)
    assert got.live is not None and len(got.live) < p
    assert np.array_equal(want.live, got.live) and bits_equal(got.stats, want.stats)


def test_statistics_made_one_after_another_own_their_arrays(rng):
    """batch_stats_live reuses its working buffers from call to call: what it returns must be
    its own, so a later call (a longer segment, another abstraction) leaves it as it was."""
    X1, X2 = walk(rng, 60, 0.3), walk(rng, 140, 0.6)
    a1, a2 = rng.normal(size=(60, 2)), rng.normal(size=(140, 2))
    r1, r2 = rng.normal(size=60), rng.normal(size=140)
    first, _ = batch_stats_live(*BASIS.band(X1), BASIS.n_basis, a1, r1, RHO)
    kept = {k: getattr(first, k).copy() for k in ("A", "b", "z", "c", "d")}
    batch_stats_live(*BASIS.band(X2), BASIS.n_basis, a2, r2, RHO)
    for k, v in kept.items():
        assert getattr(first, k).tobytes() == v.tobytes(), k

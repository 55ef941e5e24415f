"""Statistics packed to the functions their samples reach (`Packed`), and their sums.

A segment's samples reach few of a basis' functions (a third, typically): the others' rows
and columns of A, and entries of b, z, c, are exactly +0.0. Packed statistics hold the
value-basis arrays over the reached functions alone; `unpacked()` restores the full arrays
bit for bit (the zeros' signs too). The map builds each demonstration's statistics packed
(`stats.batch_stats_live`), sums a chunk's packed (`add_packed`) and sends them packed
(`repack`); the reduce keeps them so and builds the solve tasks from them: the same numbers
as full arrays summed and packed, without ever forming the n_basis^2 arrays.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from sas_pipe.model.stats import Stats


def value_arrays(s: Stats) -> list[str]:
    """The Stats fields indexed by the value basis' functions (rows, and columns of A)."""
    names = ["A", "b", "z", "c"]
    if s.Ap is not None and not s.own_policy_basis:   # uniform weights in the value basis
        names += ["Ap", "cp"]
    return names


def pack_to(s: Stats, idx: np.ndarray, dead: np.ndarray) -> Stats | None:
    """s with its value-basis arrays restricted to idx, or None unless every entry outside is
    +0.0 (then the restriction loses nothing, not even the sign of a zero)."""
    fields = {}
    for name in value_arrays(s):
        x = getattr(s, name)
        parts = [x[dead]] + ([x[:, dead]] if name in ("A", "Ap") else [])
        # +0.0 is the one float64 whose bits are all zero (-0.0 and NaN are not)
        if any(pt.view(np.uint64).any() for pt in parts):
            return None
        fields[name] = x[np.ix_(idx, idx)] if name in ("A", "Ap") else x[idx]
    return dataclasses.replace(s, **fields)


def unpack_to(s: Stats, idx: np.ndarray, p: int) -> Stats:
    fields = {}
    flat = None
    for name in value_arrays(s):
        x = getattr(s, name)
        if name in ("A", "Ap"):
            # the q x q block to its places by flat index (a fancy assignment to the raveled
            # array: a third of the time of np.ix_'s or np.put's, which were most of a
            # chunk's sum; the same entries, copied)
            if flat is None:
                flat = (idx[:, None] * p + idx).ravel()
            full = np.zeros((p, p))
            full.reshape(-1)[flat] = x.ravel()
        else:
            full = np.zeros((p,) + x.shape[1:])
            full[idx] = x
        fields[name] = full
    return dataclasses.replace(s, **fields)


@dataclass(frozen=True)
class Packed:
    """Statistics with their value-basis arrays restricted to the functions `live` (every
    entry outside them +0.0, so that `unpacked()` restores the same bits); live None: not
    packed."""

    stats: Stats
    live: np.ndarray | None
    p: int

    def unpacked(self) -> Stats:
        return self.stats if self.live is None else unpack_to(self.stats, self.live, self.p)

    def diagonal(self) -> np.ndarray:
        """(p,) the diagonal of the unpacked A (its entries outside `live` are +0.0)."""
        if self.live is None:
            return np.diagonal(self.stats.A).copy()
        out = np.zeros(self.p)
        out[self.live] = np.diagonal(self.stats.A)
        return out


def pack(s: Stats) -> Packed:
    """s packed to the functions with a non-zero diagonal in its A, when that loses nothing."""
    p = s.A.shape[0]
    diag = np.diagonal(s.A) != 0
    if diag.all():
        return Packed(s, None, p)
    idx, dead = np.flatnonzero(diag), np.flatnonzero(~diag)
    packed = pack_to(s, idx, dead)
    return Packed(s, None, p) if packed is None else Packed(packed, idx, p)




def add_packed(x: Packed, y: Packed) -> Packed:
    """x + y (`Stats.add`) over the union of their functions: the same bits as the sum of
    their unpacked statistics, restricted to it (entries outside are +0.0 in both; inside,
    each is the same addition). x is the accumulator: its arrays may be reused."""
    if x.live is None or y.live is None:
        return Packed(x.unpacked().add(y.unpacked()), None, x.p)
    xs, ys = x.stats, y.stats
    if len(x.live) == x.p:       # the sum has every function (widened): y's are in place
        u, pos = x.live, y.live
    else:
        inside = np.zeros(x.p, dtype=bool)
        inside[x.live] = True
        if inside[y.live].all():     # y's functions are among x's (most of a chunk's sums)
            u = x.live
        else:
            u = np.union1d(x.live, y.live)
            if 2 * len(u) > x.p:
                # past half the basis the sum takes every function: later sums then add in
                # place instead of widening again (the entries no sample reached stay +0.0,
                # and repack packs them away as before)
                u = np.arange(x.p)
            xs = unpack_to(xs, np.searchsorted(u, x.live), len(u))
        pos = np.searchsorted(u, y.live)
    if xs.separate_policy != ys.separate_policy:    # Stats.add's own-policy rules
        return Packed(xs.add(unpack_to(ys, pos, len(u))), u, x.p)
    _add_block(xs, ys, pos, len(u))
    return Packed(xs, u, x.p)


def _add_block(xs: Stats, ys: Stats, pos: np.ndarray, n: int) -> None:
    """xs.add(unpack_to(ys, pos, n)), in place, without unpacking ys' matrices: the same bits.

    The unpacked form adds +0.0 to the entries of A (and of a value-basis policy's Ap) outside
    ys' block, which changes an entry only if it is -0.0, and those never are: they are sums
    of products of non-negative numbers (the RBF values and the weights). The vectors (b, c,
    can hold -0.0) are unpacked and added whole, as Stats.add does."""
    xs._same_policy_basis(ys)
    names = value_arrays(ys)
    flat = (pos[:, None] * n + pos).ravel()
    for name in names:
        x, y = getattr(xs, name), getattr(ys, name)
        if name in ("A", "Ap"):
            x.reshape(-1)[flat] += y.ravel()   # flat indices are distinct: a plain add
        else:
            full = np.zeros((n,) + y.shape[1:])
            full[pos] = y
            x += full
    if ys.own_policy_basis:        # a policy in its own basis: its arrays are not packed
        xs.Ap += ys.Ap
        xs.cp += ys.cp
    if ys.separate_policy:
        xs.dp += ys.dp
    xs.add_sample_sums(ys)


def repack(s: Packed) -> Packed:
    """pack(s.unpacked()), without unpacking: packed to the functions with a non-zero
    diagonal in A when every entry outside them is +0.0, else unpacked."""
    if s.live is None:
        return pack(s.stats)
    diag = np.diagonal(s.stats.A) != 0
    if diag.all():
        return Packed(s.stats, None, s.p) if len(s.live) == s.p else s
    keep, dead = np.flatnonzero(diag), np.flatnonzero(~diag)
    packed = pack_to(s.stats, keep, dead)
    if packed is None:
        return Packed(s.unpacked(), None, s.p)
    return Packed(packed, s.live[keep], s.p)

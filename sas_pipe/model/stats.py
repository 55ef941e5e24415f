"""The statistics of the paper's Fig. 2 for one demonstration's samples of one segment.

For samples j = 0..T-1 (the segment's steps in order) with features Phi_j (n_basis,), actions
a_j (n_motor,) and rewards r_j, Fig. 2 run to the segment's last sample gives

    A = sum_j rho^(T-1-j) Phi_j Phi_j^T          b = sum_j rho^(T-1-j) R_j Phi_j
    z = sum_j rho^(T-1-j) Phi_j                  c = sum_j rho^(T-1-j) Phi_j a_j^T
    d = sum_j rho^(T-1-j) a_j * a_j              R_j = r_j + r_{j+1} + ... + r_{T-1}

(R_j is the undiscounted return to the segment's end: the b recursion of Fig. 2 adds r_t to the
return of every earlier sample.) Besides the paper's five we keep three scalars that make the
other criteria possible without another pass: q = sum_j rho^(T-1-j) R_j^2 (the R^2 term the
paper drops, so e_value + q is the weighted residual), y = sum_j rho^(T-1-j) R_j (needed to
update q one sample at a time) and the weight sum sw = sum_j rho^(T-1-j).

The policy fit may be weighted differently from the value fit (`policy_weighting`,
docs/select.md): with "uniform" every sample of the segment weighs 1 in the policy's
statistics Ap = sum_j Phi_j Phi_j^T, cp = sum_j Phi_j a_j^T, dp = sum_j a_j * a_j, kept beside
the paper's rho-weighted A, c, d (the value fit and the paper's e_policy keep those). With
"rho" (the paper's) the policy uses A, c, d themselves and nothing extra is kept.

The policy may also be fitted in a basis of its own (`policy_basis`, docs/select.md): then
Ap, cp, dp are accumulated from that basis' features Psi_j (p2 functions, not p), with the
policy's weighting, from the first sample on (`own_policy_basis`): they can never be derived
from A, c, d, which stay the value basis' and the paper's.

`sequential_stats` is the literal one-sample-at-a-time algorithm (what a robot runs online);
`batch_stats` computes the same numbers from whole arrays. Statistics of several
demonstrations are summed (`Stats.add`) before the single solve in `solve`.
"""

from __future__ import annotations

import dataclasses
import functools
import threading
from dataclasses import dataclass

import numpy as np


@dataclass
class Stats:
    """Fig. 2 statistics (float64), or their sum over demonstrations.

    A: (p, p), b: (p,), z: (p,), c: (p, m), d: (m,), q, y, sw: scalars,
    n: samples, n_demos: demonstrations that contributed at least one sample.
    Ap, cp, dp: the policy fit's own statistics when it is weighted otherwise than the value
    fit (uniform weights) or in its own basis; None: the policy uses A, c, d
    (`policy_stats()`).
    own_policy_basis: Ap (p2, p2), cp (p2, m), dp (m,) are over the policy's own basis, so
    they are always present and only add to statistics of the same kind.
    """

    A: np.ndarray
    b: np.ndarray
    z: np.ndarray
    c: np.ndarray
    d: np.ndarray
    q: float = 0.0
    y: float = 0.0
    sw: float = 0.0
    n: int = 0
    n_demos: int = 0
    Ap: np.ndarray | None = None
    cp: np.ndarray | None = None
    dp: np.ndarray | None = None
    own_policy_basis: bool = False

    @classmethod
    def zeros(cls, p: int, m: int, p_policy: int | None = None) -> Stats:
        """Statistics of no samples; with `p_policy`, of a policy in its own basis of that
        many functions."""
        s = cls(np.zeros((p, p)), np.zeros(p), np.zeros(p), np.zeros((p, m)), np.zeros(m))
        if p_policy is not None:
            s.Ap, s.cp, s.dp = np.zeros((p_policy, p_policy)), np.zeros((p_policy, m)), np.zeros(m)
            s.own_policy_basis = True
        return s

    def zeros_like(self) -> Stats:
        """Statistics of no samples with the same shapes and policy layout as these."""
        p, m = self.c.shape
        return Stats.zeros(p, m, self.Ap.shape[0] if self.own_policy_basis else None)

    @property
    def separate_policy(self) -> bool:
        return self.Ap is not None

    def policy_stats(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, c, d) the policy is fitted to: its own when kept, else the value fit's."""
        if self.Ap is None:
            return self.A, self.c, self.d
        return self.Ap, self.cp, self.dp

    def _own_policy(self) -> None:
        """Keep separate policy statistics, equal to the value fit's so far (right for zeros,
        and for statistics whose policy was weighted like the value fit). Never for a policy
        in another basis: A is not its statistics (those carry their own from the start)."""
        if self.Ap is None:
            self.Ap, self.cp, self.dp = self.A.copy(), self.c.copy(), self.d.copy()

    def _same_policy_basis(self, other: Stats) -> None:
        if self.own_policy_basis != other.own_policy_basis:
            raise ValueError("cannot combine statistics of a policy in its own basis with "
                             "statistics of a policy in the value basis (build both with the "
                             "same policy basis: Stats.zeros(p, m, p_policy) / zeros_like)")

    def add(self, other: Stats) -> Stats:
        """In-place sum (the reduce); returns self."""
        self._same_policy_basis(other)
        if self.separate_policy or other.separate_policy:
            self._own_policy()
            oA, oc, od = other.policy_stats()
            self.Ap += oA
            self.cp += oc
            self.dp += od
        self.A += other.A
        self.b += other.b
        self.z += other.z
        self.c += other.c
        self.add_sample_sums(other)
        return self

    def add_sample_sums(self, other: Stats) -> None:
        """The sums no basis function indexes (d, q, y, sw, n, n_demos), in place: `add`'s
        last part, which a packed sum (model/packed.py) shares."""
        self.d += other.d
        self.q += other.q
        self.y += other.y
        self.sw += other.sw
        self.n += other.n
        self.n_demos += other.n_demos

    def copy(self) -> Stats:
        pol = ((self.Ap.copy(), self.cp.copy(), self.dp.copy()) if self.separate_policy
               else (None, None, None))
        return Stats(self.A.copy(), self.b.copy(), self.z.copy(), self.c.copy(), self.d.copy(),
                     self.q, self.y, self.sw, self.n, self.n_demos, *pol, self.own_policy_basis)

    def minus(self, other: Stats) -> Stats:
        """self - other, a new Stats (for held-out fits)."""
        self._same_policy_basis(other)
        pol: tuple = (None, None, None)
        if self.separate_policy or other.separate_policy:
            (sA, sc, sd), (oA, oc, od) = self.policy_stats(), other.policy_stats()
            pol = (sA - oA, sc - oc, sd - od)
        return Stats(self.A - other.A, self.b - other.b, self.z - other.z, self.c - other.c,
                     self.d - other.d, self.q - other.q, self.y - other.y, self.sw - other.sw,
                     self.n - other.n, self.n_demos - other.n_demos, *pol,
                     self.own_policy_basis)

    def restrict(self, keep: np.ndarray, keep_policy: np.ndarray | None = None) -> Stats:
        """These statistics over the value basis' functions `keep` alone (A, b, z, c, and a
        uniform-weight policy's Ap, cp in the value basis), and a policy in its own basis over
        its functions `keep_policy` (None: all of them): a new Stats, the fit over the kept
        functions (`solve(..., support="data")`)."""
        keep = np.asarray(keep, dtype=np.int64)
        sub = np.ix_(keep, keep)
        pol: tuple = (None, None, None)
        if self.separate_policy:
            kp = (keep if not self.own_policy_basis
                  else np.arange(self.Ap.shape[0]) if keep_policy is None
                  else np.asarray(keep_policy, dtype=np.int64))
            pol = (self.Ap[np.ix_(kp, kp)], self.cp[kp], self.dp.copy())
        return Stats(self.A[sub], self.b[keep], self.z[keep], self.c[keep], self.d.copy(),
                     self.q, self.y, self.sw, self.n, self.n_demos, *pol,
                     self.own_policy_basis)

    def policy_restricted(self, keep: np.ndarray, keep_policy: np.ndarray | None = None
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """restrict(keep, keep_policy).policy_stats() of statistics with a policy of their
        own (Ap, cp, dp), without restricting the value basis' arrays: the same arrays."""
        if self.own_policy_basis:
            kp = (np.arange(self.Ap.shape[0]) if keep_policy is None
                  else np.asarray(keep_policy, dtype=np.int64))
        else:
            kp = np.asarray(keep, dtype=np.int64)
        return self.Ap[np.ix_(kp, kp)], self.cp[kp], self.dp.copy()


def segment_rewards(T: int) -> np.ndarray:
    """The paper's default reward for a segment of T samples: -1 a step, +1000 on the last."""
    r = -np.ones(T)
    if T:
        r[-1] += 1000.0
    return r


def returns(r: np.ndarray) -> np.ndarray:
    """R_j = sum_{k >= j} r_k: (T,) undiscounted return to the segment's end."""
    return np.cumsum(np.asarray(r, np.float64)[::-1])[::-1].copy()


def weights(T: int, rho: float) -> np.ndarray:
    """rho^(T-1-j) for j = 0..T-1: each sample's weight relative to the last one."""
    return rho ** np.arange(T - 1, -1, -1, dtype=np.float64)


def sequential_stats(Phi: np.ndarray, a: np.ndarray, r: np.ndarray, rho: float,
                     Psi: np.ndarray | None = None) -> Stats:
    """The literal Fig. 2 loop, one sample at a time.

    Phi: (T, p), a: (T, m), r: (T,). Also updates q and y with the same recursion shape:
    adding r_t to every earlier return gives q_t = rho (q + 2 r_t y + r_t^2 sw) + r_t^2 and
    y_t = rho (y + r_t sw) + r_t, with sw the weight sum before sample t.
    Psi: (T, p2) features of a policy in its own basis: its Ap, cp, dp follow Fig. 2's A, c,
    d recursion (the paper's rho weighting) on Psi.
    """
    Phi = np.asarray(Phi, np.float64)
    a = np.asarray(a, np.float64).reshape(len(Phi), -1)
    T, p = Phi.shape
    s = Stats.zeros(p, a.shape[1], None if Psi is None else np.shape(Psi)[1])
    A, b, z, c, d = s.A, s.b, s.z, s.c, s.d
    q = y = sw = 0.0
    for t in range(T):
        phi, at, rt = Phi[t], a[t], float(r[t])
        if Psi is not None:
            psi = np.asarray(Psi[t], np.float64)
            s.Ap *= rho
            s.Ap += np.outer(psi, psi)
            s.cp *= rho
            s.cp += np.outer(psi, at)
            s.dp *= rho
            s.dp += at * at
        A *= rho
        A += np.outer(phi, phi)
        b *= rho
        b += rho * rt * z + rt * phi          # uses z_{t-1}: update z after b
        z *= rho
        z += phi
        c *= rho
        c += np.outer(phi, at)
        d *= rho
        d += at * at
        q = rho * (q + 2.0 * rt * y + rt * rt * sw) + rt * rt
        y = rho * (y + rt * sw) + rt
        sw = rho * sw + 1.0
    s.q, s.y, s.sw, s.n, s.n_demos = q, y, sw, T, int(T > 0)
    return s


def dense_from_band(cols: np.ndarray, vals: np.ndarray, p: int) -> np.ndarray:
    """(T, p) Phi from the banded form. Live columns never repeat within a row; zero-valued
    slots are parked on the constant (last) column, which the last slot then sets."""
    T = cols.shape[0]
    Phi = np.zeros((T, p))
    Phi[np.arange(T)[:, None], cols] = vals
    Phi[:, p - 1] = vals[:, -1]
    return Phi


BLOCK_SAMPLES = 32  # samples per block of the banded accumulation


def gram_banded(cols: np.ndarray, vals: np.ndarray, w: np.ndarray, p: int,
                block: int = BLOCK_SAMPLES) -> np.ndarray:
    """sum_j w_j Phi_j Phi_j^T from the banded form (cols, vals), each (T, K).

    Each sample activates at most K of the p functions (a band of a few per variable), and a
    trajectory moves little within a few samples, so the `block` consecutive samples of a
    block together touch few functions. Each block is compacted to the functions it touches
    (at most P of them), the compact Gram matrices of all blocks are one batched matrix
    product (n_blocks, P, block) @ (n_blocks, block, P), and they are scattered into A once.
    Cost about T P^2 instead of the dense T p^2; the same sums up to rounding.
    """
    T, K = cols.shape
    if T == 0:
        return np.zeros((p, p))
    nb = -(-T // block)
    pad = nb * block - T
    sv = vals * np.sqrt(w)[:, None]
    if pad:   # padding samples: zero values on the constant's column
        cols = np.vstack([cols, np.full((pad, K), p - 1, dtype=cols.dtype)])
        sv = np.vstack([sv, np.zeros((pad, K))])
    cols3 = cols.reshape(nb, block, K)
    bidx = np.broadcast_to(np.arange(nb)[:, None, None], cols3.shape)
    present = np.zeros((nb, p), dtype=bool)
    present[bidx, cols3] = True
    rank = np.cumsum(present, axis=1) - 1            # compact position of each function
    P = int(present.sum(axis=1).max())
    sv3 = sv.reshape(nb, block, K)
    live = sv3 != 0.0                                # live columns never repeat in a row
    bi, ti, ki = np.nonzero(live)
    C = np.zeros((nb, block, P))
    C[bi, ti, rank[bi, cols3[bi, ti, ki]]] = sv3[bi, ti, ki]
    G = np.matmul(C.transpose(0, 2, 1), C)           # (nb, P, P)
    # global index of each compact position; unused positions go to a dummy row/column p
    gidx = np.full((nb, P), p, dtype=np.int64)
    pb, pc = np.nonzero(present)
    gidx[pb, rank[pb, pc]] = pc
    flat = (gidx[:, :, None] * (p + 1) + gidx[:, None, :]).ravel()
    A = np.bincount(flat, G.ravel(), minlength=(p + 1) ** 2).reshape(p + 1, p + 1)
    return A[:p, :p].copy()


def live_columns(cols: np.ndarray, vals: np.ndarray, p: int) -> np.ndarray:
    """The functions some sample of the banded form (cols, vals) activates, ascending (the
    constant, the last, always)."""
    present = np.zeros(p, dtype=bool)
    present[cols[vals != 0]] = True
    present[p - 1] = True
    return np.flatnonzero(present)


def compact_from_band(cols: np.ndarray, vals: np.ndarray, p: int, idx: np.ndarray
                      ) -> np.ndarray:
    """(T, len(idx)) the columns idx of Phi (dense_from_band), built without the others.
    Every function a sample activates must be in idx (live_columns)."""
    T, q = cols.shape[0], len(idx)
    pos = np.full(p, q, dtype=np.int64)        # the others to a dummy column, dropped
    pos[idx] = np.arange(q)
    C = np.zeros((T, q + 1))
    C[np.arange(T)[:, None], pos[cols]] = vals
    C[:, pos[p - 1]] = vals[:, -1]             # the constant (parked zeros share its column)
    return C[:, :q]


POLICY_WEIGHTINGS = ("rho", "uniform")
ACCUMULATION_METHODS = ("live", "banded", "dense")


def _weighted_sums(cols: np.ndarray, vals: np.ndarray, p: int, w: np.ndarray,
                   x: np.ndarray, method: str) -> tuple[np.ndarray, np.ndarray]:
    """(sum_j w_j Phi_j Phi_j^T, sum_j w_j Phi_j x_j^T) for x (T, k)."""
    if method == "dense":
        Phi = dense_from_band(cols, vals, p)
        wPhi = Phi * w[:, None]     # made once for both sums
        return wPhi.T @ Phi, wPhi.T @ x
    if method == "live":
        idx = live_columns(cols, vals, p)
        C = compact_from_band(cols, vals, p, idx)
        wC = C * w[:, None]
        A = np.zeros((p, p))
        A[np.ix_(idx, idx)] = wC.T @ C
        cx = np.zeros((p, x.shape[1]))
        cx[idx] = wC.T @ x
        return A, cx
    flat = cols.ravel()
    wv = vals * w[:, None]
    cx = (np.stack([np.bincount(flat, (wv * x[:, k:k + 1]).ravel(), minlength=p)
                    for k in range(x.shape[1])], axis=1) if x.shape[1] else np.zeros((p, 0)))
    return gram_banded(cols, vals, w, p), cx


@dataclass(frozen=True)
class PolicyBand:
    """A policy basis' banded features of the same samples (Basis.band of its columns).

    cols, vals: (T, K2), p: its n_basis, method: one of ACCUMULATION_METHODS, as
    batch_stats'."""

    cols: np.ndarray
    vals: np.ndarray
    p: int
    method: str = "dense"


def batch_stats(cols: np.ndarray, vals: np.ndarray, p: int, a: np.ndarray, r: np.ndarray,
                rho: float, method: str = "dense", policy_weighting: str = "rho",
                policy_band: PolicyBand | None = None) -> Stats:
    """The Fig. 2 statistics from whole arrays (same numbers as `sequential_stats`).

    cols, vals: (T, K) banded features (Basis.band), p: n_basis, a: (T, m), r: (T,).
    method: "live" (one matrix product over the functions the samples activate),
    "dense" (scatter to Phi, one matrix product over all p) or "banded" (blocks of samples,
    gram_banded). The same numbers up to rounding.
    policy_weighting: "rho" (the policy shares A, c, d) or "uniform" (Ap, cp, dp with every
    sample weighted 1 are kept too; see the module doc).
    policy_band: the features of a policy in its own basis: Ap, cp, dp are accumulated from
    them with the policy's weighting (rho or uniform), and A, c, d are the value basis' alone.
    """
    if policy_weighting not in POLICY_WEIGHTINGS:
        raise ValueError(f"policy_weighting must be one of {POLICY_WEIGHTINGS}")
    T = cols.shape[0]
    a = np.asarray(a, np.float64).reshape(T, -1)
    m = a.shape[1]
    uniform = policy_weighting == "uniform"
    if T == 0:
        s = Stats.zeros(p, m, None if policy_band is None else policy_band.p)
        if uniform and policy_band is None:
            s._own_policy()
        return s
    if method == "live":   # (batch_stats_live makes its weights and returns)
        s, idx = batch_stats_live(cols, vals, p, a, r, rho, policy_weighting, policy_band)
        # the q x q blocks go to their places by flat index (a fancy assignment to the
        # raveled array: a third of the time of np.ix_'s or np.put's at 4 variables x 50;
        # the same entries, copied)
        flat = (idx[:, None] * p + idx).ravel()
        for name in ("A", "b", "z", "c") + (("Ap", "cp") if s.Ap is not None
                                            and not s.own_policy_basis else ()):
            x = getattr(s, name)
            if name in ("A", "Ap"):
                full = np.zeros((p, p))
                full.reshape(-1)[flat] = x.ravel()
            else:
                full = np.zeros((p,) + x.shape[1:])
                full[idx] = x
            setattr(s, name, full)     # s is batch_stats_live's own, new object
        return s
    w = weights(T, rho)
    R = returns(r)
    if method == "dense":
        Phi = dense_from_band(cols, vals, p)
        wPhi = Phi * w[:, None]
        # A from the weighted features already made: one (T, p) array fewer (a third array
        # of that size alive made glibc hand the heap's top back and fault it in again on
        # every call: 2.2x the time at 4 x 50)
        A, b, z, c = wPhi.T @ Phi, wPhi.T @ R, wPhi.sum(axis=0), wPhi.T @ a
    else:
        A = gram_banded(cols, vals, w, p)
        flat = cols.ravel()
        wv = vals * w[:, None]

        def spread(x: np.ndarray) -> np.ndarray:   # sum_j x_j Phi_j, from the band
            return np.bincount(flat, (wv * x[:, None]).ravel(), minlength=p)

        b, z = spread(R), np.bincount(flat, wv.ravel(), minlength=p)
        c = np.stack([spread(a[:, k]) for k in range(m)], axis=1) if m else np.zeros((p, 0))
    s = Stats(A=A, b=b, z=z, c=c, d=(w[:, None] * a * a).sum(axis=0), q=float(w @ (R * R)),
              y=float(w @ R), sw=float(w.sum()), n=T, n_demos=1)
    if policy_band is not None:
        _own_policy_sums(s, policy_band, np.ones(T) if uniform else w, a)
    elif uniform:
        s.Ap, s.cp = _weighted_sums(cols, vals, p, np.ones(T), a, method)
        s.dp = (a * a).sum(axis=0)
    return s


def _own_policy_sums(s: Stats, pb: PolicyBand, pw: np.ndarray, a: np.ndarray) -> None:
    """The policy's statistics in its own basis (`pb`), weighted by `pw`, set on `s`."""
    s.Ap, s.cp = _weighted_sums(pb.cols, pb.vals, pb.p, pw, a, pb.method)
    s.dp = (pw[:, None] * a * a).sum(axis=0)
    s.own_policy_basis = True


def batch_stats_live(cols: np.ndarray, vals: np.ndarray, p: int, a: np.ndarray,
                     r: np.ndarray, rho: float, policy_weighting: str = "rho",
                     policy_band: PolicyBand | None = None) -> tuple[Stats, np.ndarray]:
    """batch_stats(..., method="live") over the functions the samples activate alone: (s,
    idx), s's value-basis arrays (A, b, z, c, and a uniform-weight policy's Ap, cp in the
    value basis) over the functions idx (`live_columns`), the other fields batch_stats'.
    batch_stats' "live" arrays are these scattered into zeros, so the same bits; the map
    sums them so (model/packed.py) and never forms the n_basis^2 arrays. T > 0.

    Every rho-weighted sum is one matrix product: the columns [Phi_idx, R, 1, a] of the
    samples, each row scaled by sqrt(w_j), times their own transpose, gives A, b, z, c in
    its first q rows and q, y, sw, d in the rest. At 4 variables x 50 one product instead of
    seven numpy calls is most of the time saved (the calls, not the arithmetic, cost it);
    the sums equal batch_stats(..., "dense")'s up to rounding (w_j = sqrt(w_j)^2 to an ulp).
    """
    if policy_weighting not in POLICY_WEIGHTINGS:
        raise ValueError(f"policy_weighting must be one of {POLICY_WEIGHTINGS}")
    T = cols.shape[0]
    if T == 0:
        raise ValueError("batch_stats_live needs samples")
    a = np.asarray(a, np.float64).reshape(T, -1)
    m = a.shape[1]
    uniform = policy_weighting == "uniform"
    idx = live_columns(cols, vals, p)
    q = len(idx)
    M = _live_design(cols, vals, p, idx, m)
    if uniform and policy_band is None:
        C1 = M[:, :q].copy()        # before the weights: the policy's own sums are unweighted
    M[:, q] = returns(r)
    M[:, q + 1] = 1.0
    M[:, q + 2:] = a
    M *= root_weights(T, rho)[:, None]
    n = M.shape[1]
    G = np.matmul(M.T, M, out=_scratch("gram", n * n).reshape(n, n))
    # each array its own contiguous copy: the sums add into them in place through flat
    # views (model/packed.py), which a block of G would silently copy instead
    s = Stats(A=G[:q, :q].copy(), b=G[:q, q].copy(), z=G[:q, q + 1].copy(),
              c=G[:q, q + 2:].copy(),
              d=np.diagonal(G[q + 2:, q + 2:]).copy(), q=float(G[q, q]),
              y=float(G[q, q + 1]), sw=float(G[q + 1, q + 1]), n=T, n_demos=1)
    if policy_band is not None:
        _own_policy_sums(s, policy_band, np.ones(T) if uniform else weights(T, rho), a)
    elif uniform:
        # _weighted_sums(..., "live") over the same functions, without the scatter
        s.Ap, s.cp = C1.T @ C1, C1.T @ a
        s.dp = (a * a).sum(axis=0)
    return s, idx


def _live_design(cols: np.ndarray, vals: np.ndarray, p: int, idx: np.ndarray, m: int
                 ) -> np.ndarray:
    """(T, len(idx) + 2 + m) zeros with the columns idx of Phi (compact_from_band) in front,
    by one flat scatter. Every function a sample activates is in idx; a slot whose value is
    0 goes to the constant's column (the last of idx), which is then set whole."""
    T, q = cols.shape[0], len(idx)
    n = q + 2 + m
    pos = np.full(p, q - 1, dtype=np.int64)
    pos[idx] = np.arange(q)
    flat = pos[cols]
    flat += np.arange(0, T * n, n)[:, None]
    M = _scratch("design", T * n).reshape(T, n)
    M.fill(0.0)
    M.reshape(-1)[flat.ravel()] = vals.ravel()
    M[:, q - 1] = vals[:, -1]          # the constant (parked zeros share its column)
    return M


def _scratch(name: str, size: int) -> np.ndarray:
    """A flat float64 buffer of at least `size`, this thread's own, reused from call to call.
    A demonstration's design and its product are up to a few hundred kB, made and freed again
    for every (segment, abstraction), and glibc may hand the heap's top back to the OS and
    fault it in again on the next call. Callers copy out what they keep."""
    bufs = getattr(_SCRATCH, "bufs", None)
    if bufs is None:
        bufs = _SCRATCH.bufs = {}
    buf = bufs.get(name)
    if buf is None or buf.size < size:
        buf = bufs[name] = np.empty(max(size, 2 * (0 if buf is None else buf.size)))
    return buf[:size]


_SCRATCH = threading.local()


@functools.lru_cache(maxsize=256)
def root_weights(T: int, rho: float) -> np.ndarray:
    """sqrt(weights(T, rho)), kept per (T, rho): a segment's length recurs in every
    abstraction of a demonstration (read-only: the arrays are shared)."""
    out = np.sqrt(weights(T, rho))
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class Solution:
    """The solve of summed statistics.

    w: (p,) value weights, w_pi: (p, m) policy weights ((p2, m) in the policy's own basis),
    e_value, e_policy: the paper's errors, rss: e_value + q (weighted residual of the value
    fit), ridge_abs: the value fit's ridge,
    policy_ridge_abs: the policy fit's, rank: numerical rank of A over the kept functions,
    singular: rank < n_kept, edf: effective degrees of freedom of the value fit, trace of its
    hat matrix (A + lam I)^-1 A = sum_i e_i / (e_i + lam) over A's eigenvalues (NaN without
    with_rank).
    n_kept: the value basis' functions the fit is over (p with support "all"); support: their
    indices (None: all p); policy_support: those of a policy in its own basis (None: all, or
    the policy is in the value basis and shares `support`). w and w_pi are over all the
    declared functions, 0 on the dropped ones.
    """

    w: np.ndarray
    w_pi: np.ndarray
    e_value: float
    e_policy: float
    rss: float
    ridge_abs: float
    rank: int
    singular: bool
    edf: float = float("nan")
    policy_ridge_abs: float = float("nan")
    n_kept: int = 0
    support: np.ndarray | None = None
    policy_support: np.ndarray | None = None


# Eigenvalues of A below this fraction of the largest count as zero (numerical rank).
RANK_RTOL = 1e-12


def ridge_for(A: np.ndarray, ridge: float, n: int | None = None) -> float:
    """The absolute ridge: `ridge` times the mean diagonal of A (scale-free), the mean taken
    over `n` functions (default A's size: a fit over kept functions passes the declared
    basis' size, so that its ridge is the one of the fit over every function)."""
    p = A.shape[0] if n is None else n
    scale = float(np.trace(A)) / p if p else 0.0
    return ridge * scale if scale > 0 else ridge


BASIS_SUPPORTS = ("data", "all")


def supported(A: np.ndarray) -> np.ndarray:
    """The functions with support in the samples A sums (a weighted sum of outer products,
    one fold's or several folds' A): those whose diagonal is non-zero, i.e. that some sample
    activates, ascending. The truncated RBFs are exactly 0 away from a sample and every
    weight rho^k is positive, so this is the functions some sample reaches, not a
    threshold on how much."""
    return np.flatnonzero(np.diagonal(A) != 0)


def fold_supports(folds: list[Stats]) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """Per fold f, (value basis, own policy basis or None) functions that some sample of the
    *other* folds reaches: the support of the fit that predicts fold f, taken from the
    training folds' own sums (never from total - f, whose diagonal rounds), so a function
    only fold f's samples reach is not in it."""
    if not folds:
        return []
    # a function is reached by the other folds when fewer than all its reaching folds are f
    reach = np.stack([np.diagonal(f.A) != 0 for f in folds])
    count = reach.sum(axis=0)
    own = folds[0].own_policy_basis
    reach_pi = np.stack([np.diagonal(f.Ap) != 0 for f in folds]) if own else None
    count_pi = reach_pi.sum(axis=0) if reach_pi is not None else None
    out = []
    for i in range(len(folds)):
        keep = np.flatnonzero(count - reach[i] > 0)
        kp = np.flatnonzero(count_pi - reach_pi[i] > 0) if reach_pi is not None else None
        out.append((keep, kp))
    return out


def expand(w: np.ndarray, keep: np.ndarray | None, p: int) -> np.ndarray:
    """Weights (q, ...) over the kept functions -> (p, ...) over all, 0 on the others."""
    if keep is None:
        return w
    out = np.zeros((p,) + w.shape[1:])
    out[keep] = w
    return out


def ridge_solve(A: np.ndarray, rhs: np.ndarray, lam: float) -> np.ndarray:
    """(A + lam I)^-1 rhs, least squares where the system is singular."""
    M = A + lam * np.eye(A.shape[0])
    try:
        return np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(M, rhs, rcond=None)[0]


def value_error(w: np.ndarray, s: Stats) -> float:
    """The paper's e_value of weights w on statistics s: w'Aw - 2 w.b (no R^2 term)."""
    return float(w @ s.A @ w - 2.0 * w @ s.b)


def policy_error(w_pi: np.ndarray, s: Stats, own: bool = False) -> float:
    """The weighted squared action error of policy weights w_pi (p, m) on statistics s:
    sum_k w_k'A w_k - 2 w_k.c_k + d_k, with the paper's rho-weighted A, c, d, or with the
    policy's own statistics (`own`: uniform weights when kept)."""
    A, c, d = s.policy_stats() if own else (s.A, s.c, s.d)
    return policy_error_of(w_pi, A, c, d)


def policy_error_of(w_pi: np.ndarray, A: np.ndarray, c: np.ndarray, d: np.ndarray) -> float:
    """policy_error from the statistics' arrays: sum_k w_k'A w_k - 2 w_k.c_k + d_k."""
    Aw = A @ w_pi
    return float(np.sum(np.einsum("pk,pk->k", w_pi, Aw)
                        - 2.0 * np.einsum("pk,pk->k", w_pi, c) + d))


def solve(s: Stats, ridge: float, with_rank: bool = True,
          policy_ridge: float | None = None, value_joint: bool = False,
          support: str = "all") -> Solution:
    """w = (A + lam I)^-1 b, w_pi = (A + lam_pi I)^-1 c, and the errors of Fig. 2 with the
    plain A.

    The ridge lam = ridge * trace(A)/p is added only for the solve; the errors use A itself,
    as in the paper. The policy's ridge is `policy_ridge` (relative in the same way, to the
    policy's own A), or the value's when None. The policy is fitted to the policy's
    statistics (`Stats.policy_stats`: uniform weights when kept); e_policy is the paper's,
    rho-weighted, either way, except for a policy in its own basis (`own_policy_basis`),
    whose error can only be measured on its own statistics (with its weighting). A singular A
    (rank below the functions fitted, e.g. a segment shorter than the basis, basis functions
    the data never reaches with support "all", or a variable that barely moves) rests on the
    ridge and is flagged.
    value_joint: for a policy in its own basis, solve the value jointly with c (the value
    basis' policy), as a run without the policy basis does when its policy's ridge is the
    value's: the same solve gives the same value weights to the last bit.
    support: "all" (the paper's: every function of the basis) or "data": the fit is over the
    functions some sample reaches (`supported`; a policy in its own basis over its own), its
    rank, `singular` and edf are those of the kept functions' A, the ridges stay relative to
    the declared basis' mean diagonal (trace / n_basis: the same lam as "all"), and the
    weights come back over every function, 0 on the dropped ones.
    """
    if support not in BASIS_SUPPORTS:
        raise ValueError(f"support must be one of {BASIS_SUPPORTS}")
    if support == "all":
        return _solve(s, ridge, with_rank, policy_ridge, value_joint)
    p = s.A.shape[0]
    keep = supported(s.A)
    keep_pi = supported(s.Ap) if s.own_policy_basis else None
    p_pi = s.Ap.shape[0] if s.own_policy_basis else p
    sol = _solve(s.restrict(keep, keep_pi), ridge, with_rank, policy_ridge, value_joint,
                 n_value=p, n_policy=p_pi)
    return dataclasses.replace(sol, w=expand(sol.w, keep, p),
                               w_pi=expand(sol.w_pi, keep_pi if s.own_policy_basis else keep,
                                           p_pi),
                               support=keep, policy_support=keep_pi)


def _solve(s: Stats, ridge: float, with_rank: bool, policy_ridge: float | None,
           value_joint: bool, n_value: int | None = None, n_policy: int | None = None
           ) -> Solution:
    """`solve` over every function of s; the ridges' mean diagonals over n_value and
    n_policy functions (default: s's sizes)."""
    p = s.A.shape[0]
    lam = ridge_for(s.A, ridge, n_value)
    Ap, cp, _ = s.policy_stats()
    n_pi = n_policy if s.own_policy_basis else n_value
    lam_pi = ridge_for(Ap, ridge if policy_ridge is None else policy_ridge, n_pi)
    edf = float("nan")
    if with_rank:
        ev = np.linalg.eigvalsh(s.A)
        top = max(float(ev[-1]), 0.0)
        rank = int((ev > RANK_RTOL * top).sum()) if top > 0 else 0
        pos = np.clip(ev, 0.0, None)
        edf = float(np.sum(pos / (pos + lam))) if lam > 0 else float(rank)
    else:
        rank = p
    if lam_pi == lam and not s.separate_policy:
        sol = ridge_solve(s.A, np.column_stack([s.b, s.c]), lam)
        w, w_pi = sol[:, 0], sol[:, 1:]
    else:
        w = (ridge_solve(s.A, np.column_stack([s.b, s.c]), lam)[:, 0] if value_joint
             else ridge_solve(s.A, s.b, lam))
        w_pi = ridge_solve(Ap, cp, lam_pi)
    e_value = value_error(w, s)
    # the paper's (rho-weighted), whatever the fit's weights; A is not a statistic of another
    # basis, so a policy in its own is measured on its own statistics
    e_policy = policy_error(w_pi, s, own=s.own_policy_basis)
    return Solution(w, w_pi, e_value, e_policy, e_value + s.q, lam, rank, rank < p, edf,
                    lam_pi, n_kept=p)


def evaluate(w: np.ndarray, s: Stats) -> float:
    """Weighted value error of weights w on the samples summarised by s: w'Aw - 2 w.b + q."""
    return float(w @ s.A @ w - 2.0 * w @ s.b + s.q)

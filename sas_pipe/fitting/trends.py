"""The error after every step (the paper's Figs. 4 to 6), summed over demonstrations.

Definition. The demonstrations of a segment are aligned at their *end*: with T_max the longest
demonstration's length, sample j of a demonstration of length T_d sits at step
k = j + (T_max - T_d), so every demonstration's last sample is at step T_max - 1 (the goal,
which the paper's weighting emphasises). At step k the trend is the e_value of the fit from the
statistics summed over demonstrations, each contributing Fig. 2 run over its samples up to
step k, i.e. its first T_d - (T_max - 1 - k) samples (none if that is <= 0), with the rewards
as logged: what Fig. 2 run online would give after that many samples, so the +1000 of the
segment's end arrives only at the last step. The last point is therefore exactly the final
e_value of selection.parquet. (Aligned at the end, no demonstration stops before the last
step, which is what makes the recursion below a plain Fig. 2 recursion.)

How, with memory flat in the number of demonstrations. Every Fig. 2 statistic X follows
X^d_k = rho X^d_{k-1} + inc^d_k, and before a demonstration starts X^d = 0. So the sum
S_k = sum_d X^d_k obeys S_k = rho S_{k-1} + Inc_k, with Inc_k the sum of the increments
arriving at step k. One pass over the demonstrations accumulates Inc_k (a (p, p) matrix per
step for A, a p-vector for b); the recursion gives every S_k and a batched Cholesky solve every
error. Memory is O(T_max p^2) per abstraction, independent of the number of demonstrations; a
trend task holds as many abstractions of one segment as fit in `trend_memory_mb`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sas_pipe.fitting.demo import DemoArrays, RunPlan, load_demo
from sas_pipe.model.linalg import routines
from sas_pipe.model.stats import segment_rewards


@dataclass(frozen=True)
class TrendPart:
    """A segment and some abstractions (indices into plan.abstractions) of a trend task."""

    segment: str
    abstractions: tuple[int, ...]
    t_max: int
    # per abstraction, the functions some sample of the segment reaches (None: all)
    live: tuple[np.ndarray, ...] | None = None


@dataclass(frozen=True)
class TrendItem:
    """One trend task: its parts (segments and abstractions), fed from one read of each
    table (a task per segment read every table once per segment: most of the pass's I/O)."""

    parts: tuple[TrendPart, ...]
    paths: tuple[Path, ...]
    plan: RunPlan
    ridge: float


@dataclass
class TrendResult:
    segment: str
    errors: dict[str, np.ndarray]     # abstraction -> (t_max,) error per step
    n_samples: np.ndarray             # (t_max,) samples used at each step


def decayed_cumsum(X: np.ndarray, rho: float) -> np.ndarray:
    """Y_k = rho Y_{k-1} + X_k along axis 0 (Y_{-1} = 0), in blocks so rho^-j cannot overflow."""
    Y = np.empty_like(X)
    carry = np.zeros(X.shape[1:])
    B = 128
    for s in range(0, len(X), B):
        blk = X[s:s + B]
        n = len(blk)
        up = rho ** -np.arange(n, dtype=np.float64)
        down = rho ** np.arange(n, dtype=np.float64)
        shape = (n,) + (1,) * (X.ndim - 1)
        Y[s:s + n] = (np.cumsum(blk * up.reshape(shape), axis=0) * down.reshape(shape)
                      + rho * down.reshape(shape) * carry)
        carry = Y[s + n - 1]
    return Y


DEMO_BATCH = 64  # demonstrations whose step-k outer products are summed by one matrix product
STEP_CHUNK = 16  # steps per batched Cholesky


def bytes_per_abstraction(t_max: int, p: int, n_visits: int, nnz: int) -> int:
    """Trend memory one abstraction of p live functions holds through a trend task, over
    n_visits visits of its segment with nnz banded entries a sample: Inc_b and the summed
    features (t_max p each), the buffered bands (at most DEMO_BATCH visits of at most t_max
    samples), and Inc_A (t_max p^2) only when more than DEMO_BATCH visits must be summed
    in batches (TrendAccumulator)."""
    inc_A = t_max * p * p if n_visits > DEMO_BATCH else 0
    return 8 * (t_max * 2 * p + inc_A) + 16 * min(n_visits, DEMO_BATCH) * t_max * nnz


def flush_bytes(t_max: int, p: int, n_visits: int) -> int:
    """The batch's features by step (t_max x up to DEMO_BATCH visits x p) and a chunk of
    steps' sums, made and dropped by one accumulator at a time: a trend task needs them once,
    for its largest."""
    return 8 * (t_max * min(DEMO_BATCH, max(1, n_visits)) * p + STEP_CHUNK * p * p)


class TrendAccumulator:
    """Inc_k of A and b for one abstraction, demonstrations aligned at their end.

    Inc_A[k] is the sum over the demonstrations with a sample at step k of Phi Phi^T. Only the
    `live` functions take part (those some sample of the segment reaches, from the reduce's
    sums): every other one has Phi = 0 in every sample, so its rows of every S_k and its b
    are zero and its weight is 0 at every step; the ridge stays relative to all `p` diagonal
    entries. With RBFs that is typically 40 % of the basis, and the cost goes as its square
    (the sums) and cube (the solves). Rather than scattering each demonstration's products
    one by one, up to DEMO_BATCH demonstrations are buffered (their banded features only)
    and, for every step k, their live Phi rows form a (DEMO_BATCH, q) matrix D_k, and
    D_k^T D_k is one symmetric rank-k update per step. Only the lower triangle of Inc_A (and
    so of S_k) is kept: the Cholesky reads nothing else.

    Inc_A is only made (t_max q^2 floats) when more than DEMO_BATCH visits arrive, so that a
    batch must be summed before the next is buffered. With at most DEMO_BATCH (every run
    of up to 64 demonstrations) the one batch is still buffered when errors() is asked, and
    the steps are formed, summed and solved a chunk of STEP_CHUNK at a time, in step order:
    the same products, sums and factorisations as through Inc_A, in STEP_CHUNK q^2 floats
    (the default library at 20 demonstrations held about 1 GB per trend task in Inc_A).
    """

    def __init__(self, t_max: int, p: int, common_rewards: np.ndarray | None = None,
                 live: np.ndarray | None = None):
        """common_rewards: (t_max,) when every demonstration's reward at aligned step k is the
        same (the default segment rewards, aligned at the end: -1, ..., -1, +999), which lets
        Inc_b be formed from summed features alone (see errors()). live: the functions that
        can be non-zero (default: all p)."""
        self.p = p
        self.live = np.arange(p) if live is None else np.asarray(live, np.int64)
        q = len(self.live)
        self.q = q
        # compact position of each function; the others go to a dummy column q, never read
        self.pos = np.full(p, q, dtype=np.int64)
        self.pos[self.live] = np.arange(q)
        self.t_max = t_max
        self.inc_A: np.ndarray | None = None      # made by the first flush (see the class doc)
        self.inc_b = np.zeros((t_max, q))
        self.common_rewards = common_rewards
        self.phi_sum = np.zeros((t_max, q))
        self._buffer: list[tuple[int, np.ndarray, np.ndarray]] = []

    def _dense(self, cols: np.ndarray, vals: np.ndarray) -> np.ndarray:
        """(T, q) live features from the banded form (parked zeros: see dense_from_band)."""
        T = cols.shape[0]
        Phi = np.zeros((T, self.q + 1))
        Phi[np.arange(T)[:, None], self.pos[cols]] = vals
        Phi[:, self.pos[self.p - 1]] = vals[:, -1]
        return Phi[:, :self.q]

    def add_demo(self, cols: np.ndarray, vals: np.ndarray, r: np.ndarray, rho: float) -> None:
        T = cols.shape[0]
        if T == 0:
            return
        q, off = self.q, self.t_max - T
        if (vals[self.pos[cols] == q] != 0).any():
            raise ValueError("a feature outside the live functions given to the trends")
        if self.common_rewards is not None:
            flat = (np.arange(off, self.t_max)[:, None] * (q + 1) + self.pos[cols]).ravel()
            self.phi_sum += np.bincount(flat, vals.ravel(), minlength=self.t_max * (q + 1)
                                        ).reshape(self.t_max, q + 1)[:, :q]
        else:
            Phi = self._dense(cols, vals)
            # Inc_b: rho r_j z_{j-1} + r_j Phi_j, at step j + off.
            z = decayed_cumsum(Phi, rho)
            z_prev = np.vstack([np.zeros((1, q)), z[:-1]])
            self.inc_b[off:] += r[:, None] * (rho * z_prev + Phi)
        self._buffer.append((off, cols, vals))
        if len(self._buffer) >= DEMO_BATCH:
            self.flush()

    def _batch(self) -> tuple[np.ndarray, int]:
        """(D, first): the buffered demonstrations' live features by step, D[k - first] the
        (B, q) rows at step k, from the first step any of them reaches."""
        q, B = self.q, len(self._buffer)
        first = min(off for off, _, _ in self._buffer)
        D = np.zeros((self.t_max - first, B, q))
        for i, (off, cols, vals) in enumerate(self._buffer):
            D[off - first:, i, :] = self._dense(cols, vals)
        return D, first

    def flush(self) -> None:
        """Add the buffered demonstrations' products to Inc_A (made on the first flush)."""
        if not self._buffer:
            return
        if self.inc_A is None:
            self.inc_A = np.zeros((self.t_max, self.q, self.q))
        D, first = self._batch()
        for k in range(len(D)):
            _rank_update(D[k], self.inc_A[first + k])
        self._buffer.clear()

    def _ridge(self, A: np.ndarray, ridge: float) -> np.ndarray:
        """ridge_for of each S_k, its trace summed over all p diagonal entries as ridge_for
        sums them (the dead ones' are 0; the same summation gives the same bits)."""
        diag = np.zeros((len(A), self.p))
        diag[:, self.live] = np.diagonal(A, axis1=1, axis2=2)
        scale = diag.sum(axis=1) / self.p
        return np.where(scale > 0, ridge * scale, ridge)

    def _sums_b(self, rho: float) -> np.ndarray:
        """The summed b of every step, S_b[k] (t_max, q)."""
        q = self.q
        if self.common_rewards is not None:
            # sum_d r_k (rho z^d_{k-1} + Phi^d_k) = r_k (rho Z_{k-1} + Phi_k summed), with
            # Z the summed z (demonstrations not yet started have z = 0).
            Z = decayed_cumsum(self.phi_sum, rho)
            Z_prev = np.vstack([np.zeros((1, q)), Z[:-1]])
            self.inc_b = self.common_rewards[:, None] * (rho * Z_prev + self.phi_sum)
        return decayed_cumsum(self.inc_b, rho)

    def _steps(self, rho: float) -> Iterator[tuple[int, np.ndarray]]:
        """(s, S[s:s + STEP_CHUNK]) for every chunk of steps, S_k = rho S_{k-1} + Inc_k.

        Through Inc_A (overwritten with S, in place: one axpy per step) when it was made;
        else from the one buffered batch, STEP_CHUNK steps at a time: each step's rank
        update into zeros and its axpy are those Inc_A's would be."""
        t_max, q = self.t_max, self.q
        daxpy = routines().daxpy
        if self.inc_A is not None:
            self.flush()
            flat = self.inc_A.reshape(t_max, q * q)
            for k in range(1, t_max):
                daxpy(flat[k - 1], flat[k], a=rho)
            for s in range(0, t_max, STEP_CHUNK):
                yield s, self.inc_A[s:s + STEP_CHUNK]
            return
        D, first = self._batch() if self._buffer else (np.zeros((0, 0, q)), t_max)
        self._buffer.clear()
        prev = np.zeros(q * q)
        for s in range(0, t_max, STEP_CHUNK):
            S = np.zeros((min(STEP_CHUNK, t_max - s), q, q))
            flat = S.reshape(len(S), q * q)
            for j in range(len(S)):
                k = s + j
                if k >= first:
                    _rank_update(D[k - first], S[j])
                if k >= 1:
                    daxpy(prev, flat[j], a=rho)
                prev = flat[j]
            yield s, S

    def errors(self, rho: float, ridge: float) -> np.ndarray:
        """e_value at every step; overwrites inc_A with S_k (the memory is reused).

        With M = S + lam I = L L^T: w = M^-1 b and e = w'Sw - 2 w.b = -b'M^-1 b - lam |w|^2,
        so one Cholesky factorisation and two triangular solves per step give the error. Only
        the functions with a non-zero diagonal so far take part (the others have b = 0, so
        w = 0 there exactly); the set only grows with k, so a chunk of steps uses its last's.

        Each step is factorised afresh rather than updated from the step before: S_k is
        rho S_{k-1} plus a rank-(demonstrations at k) term, but the relative ridge moves the
        whole diagonal every step (lam_k - rho lam_{k-1} times I, a full-rank change), and a
        rank-20 update of a factor of ~80 live functions would cost about what its
        factorisation does (20 q^2 against q^3 / 3).
        """
        Sb_all = self._sums_b(rho)
        out = np.empty(self.t_max)
        for s, A in self._steps(rho):
            n = len(A)
            lam = self._ridge(A, ridge)
            act = np.flatnonzero(np.diagonal(A[-1]) > 0)
            if len(act) == 0:
                out[s:s + n] = 0.0
                continue
            ii = np.arange(len(act))
            every = len(act) == self.q
            if every:
                # every live function is active (most steps): the chunk's own sums, their
                # diagonal raised in place and restored after (the next chunk's first step
                # reads this one's last, the fallback below reads them all), not a copy
                M = A
                diag = M[:, ii, ii]
            else:
                M = A[:, act[:, None], act[None, :]]
            # a copy either way: LAPACK's triangular solves round by the vectors' alignment
            # (a view of Sb_all's rows changed the last bits)
            b = Sb_all[s:s + n][:, act]
            M[:, ii, ii] += lam[:, None]
            try:
                L = np.linalg.cholesky(M)
                if every:
                    M[:, ii, ii] = diag
                y, w = _triangular_solves(L, b)
                out[s:s + n] = (-np.einsum("ki,ki->k", y, y)
                                - lam * np.einsum("ki,ki->k", w, w))
            except np.linalg.LinAlgError:   # not positive definite (ridge 0 on a singular S)
                if every:
                    M[:, ii, ii] = diag
                Asub = A[:, act[:, None], act[None, :]]
                Asub = np.tril(Asub) + np.tril(Asub, -1).transpose(0, 2, 1)
                M = Asub.copy()
                M[:, ii, ii] += lam[:, None]
                for j in range(n):
                    wk = np.linalg.lstsq(M[j], b[j], rcond=None)[0]
                    out[s + j] = wk @ Asub[j] @ wk - 2.0 * wk @ b[j]
        return out


def _rank_update(D: np.ndarray, C: np.ndarray) -> None:
    """C += D^T D on the lower triangle of the C-ordered (q, q) C, in place, for D (B, q):
    the Fortran view of a C array is its transpose, so BLAS' "upper" is our lower."""
    routines().dsyrk(1.0, D.T, beta=1.0, c=C.T, trans=0, lower=0, overwrite_c=1)


def _triangular_solves(L: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """y = L^-1 b and w = L^-T y for a stack of lower-triangular L (K, p, p) and b (K, p).

    LAPACK's dtrtrs once per matrix: scipy's batched solve_triangular loops in Python with
    input validation per matrix, which cost more than the solves. L[k].T is the Fortran view of
    the C-ordered L[k], an upper-triangular U = L^T, so L y = b is U^T y = b (trans=1) and
    L^T w = y is U w = y, with no copy of L."""
    y, w = np.empty_like(b), np.empty_like(b)
    dtrtrs = routines().dtrtrs
    for k in range(len(L)):
        U = L[k].T
        y[k], info = dtrtrs(U, b[k], lower=0, trans=1)
        w[k], info2 = dtrtrs(U, y[k], lower=0, trans=0)
        if info or info2:
            raise np.linalg.LinAlgError(f"dtrtrs info {info or info2}")
    return y, w


def trend_task(item: TrendItem) -> list[TrendResult]:
    """Stream every demonstration (in item.paths order, each table read once) through the
    accumulators of every part; return each part's error per step."""
    plan = item.plan
    parts = []
    for part in item.parts:
        abst = [plan.abstractions[i] for i in part.abstractions]
        # Default rewards aligned at the end are the same for every demonstration at each step.
        common = segment_rewards(part.t_max) if plan.reward == "segments" else None
        live = part.live or (None,) * len(abst)
        accs = [TrendAccumulator(part.t_max, a.basis.n_basis, common, idx)
                for a, idx in zip(abst, live)]
        parts.append((part, abst, accs, np.zeros(part.t_max, dtype=np.int64)))
    for path in item.paths:
        _, df = load_demo(path, plan)
        arr = DemoArrays(df, plan)
        for part, abst, accs, n_samples in parts:
            # each visit of the segment aligned at its own end, as a demonstration is
            for idx, r in arr.visit_rows(part.segment):
                T = len(idx)
                # samples at or before step k: max(0, T - (t_max - 1 - k))
                n_samples += np.maximum(0, T - (part.t_max - 1 - np.arange(part.t_max)))
                for a, acc in zip(abst, accs):
                    cols, vals = arr.band(a.basis, idx)   # the table's band, made once
                    acc.add_demo(cols, vals, r, plan.rho)
    out = []
    for part, abst, accs, n_samples in parts:
        errors = {a.name: acc.errors(plan.rho, item.ridge) for a, acc in zip(abst, accs)}
        out.append(TrendResult(part.segment, errors, n_samples))
    return out

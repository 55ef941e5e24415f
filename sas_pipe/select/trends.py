"""The error after every step (the paper's Figs. 4 to 6), summed over demonstrations.

Definition. At step k of a segment (k = 0, 1, ...), the trend is the e_value of the fit from
the statistics summed over demonstrations, where demonstration d contributes Fig. 2 run over
its first min(k + 1, T_d) samples of the segment (with the rewards as they were logged, so
the +1000 of the segment's end arrives only at each demonstration's last sample; that is what
a robot running Fig. 2 online would see after k + 1 samples). The last point therefore
equals the final e_value.

How, with memory flat in the number of demonstrations. Every Fig. 2 statistic X follows
X^d_k = rho X^d_{k-1} + inc^d_k. Let S_k = sum_d X^d_{min(k, T_d - 1)}, Inc_k the sum of the
increments of the demonstrations still running at k, and F_k the sum of the final X^d of
those that ended before k. Then S_k = rho S_{k-1} + Inc_k + (1 - rho) F_k. So one pass over
the demonstrations accumulates Inc_k (one (p, p) matrix per step for A, a p-vector for b) and
the finals by end step; a recursion then gives every S_k and a batched solve every error.
Memory is O(T_max p^2) per abstraction, independent of the number of demonstrations; a trend
task holds as many abstractions of one segment as fit in `trend_memory_mb`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sas_pipe.select.demo import RunPlan, load_demo, segment_arrays
from sas_pipe.select.stats import dense_from_band, gram_dense, ridge_for, weights
from sas_pipe.select.tables import to_array

SOLVE_CHUNK = 16  # steps solved per batched LAPACK call (bounds the extra copies)


@dataclass(frozen=True)
class TrendItem:
    """One trend task: a segment, some abstractions (indices into plan.abstractions)."""

    segment: str
    abstractions: tuple[int, ...]
    t_max: int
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


def bytes_per_abstraction(t_max: int, p: int) -> int:
    """Trend memory of one abstraction: Inc_A (t_max p^2) and Inc_b (t_max p), float64."""
    return 8 * t_max * (p * p + p)


class _Accumulator:
    """Inc_k and end-step finals of A and b for one abstraction."""

    def __init__(self, t_max: int, p: int):
        self.p = p
        self.inc_A = np.zeros((t_max, p, p))
        self.inc_b = np.zeros((t_max, p))
        self.end_A: dict[int, np.ndarray] = {}
        self.end_b: dict[int, np.ndarray] = {}

    def add_demo(self, cols: np.ndarray, vals: np.ndarray, r: np.ndarray, rho: float) -> None:
        T, K = cols.shape
        if T == 0:
            return
        p = self.p
        Phi = dense_from_band(cols, vals, p)
        # Inc_A: each live product lands once per step (live columns never repeat in a row).
        live = vals != 0.0
        both = live[:, :, None] & live[:, None, :]
        t = np.broadcast_to(np.arange(T)[:, None, None], both.shape)
        flat = (t * p + cols[:, :, None]) * p + cols[:, None, :]
        prod = vals[:, :, None] * vals[:, None, :]
        self.inc_A.reshape(-1)[flat[both]] += prod[both]
        # Inc_b: rho r_t z_{t-1} + r_t Phi_t.
        z = decayed_cumsum(Phi, rho)
        z_prev = np.vstack([np.zeros((1, p)), z[:-1]])
        inc_b = r[:, None] * (rho * z_prev + Phi)
        self.inc_b[:T] += inc_b
        w = weights(T, rho)
        k = T - 1
        A_end = gram_dense(Phi, w)
        b_end = w @ inc_b
        if k in self.end_A:
            self.end_A[k] += A_end
            self.end_b[k] += b_end
        else:
            self.end_A[k], self.end_b[k] = A_end, b_end

    def errors(self, rho: float, ridge: float) -> np.ndarray:
        """e_value at every step; overwrites inc_A with S_k (the memory is reused)."""
        t_max, p = self.inc_b.shape
        F_A, F_b = np.zeros((p, p)), np.zeros(p)
        S_A, S_b = np.zeros((p, p)), np.zeros(p)
        Sb_all = np.empty((t_max, p))
        for k in range(t_max):
            if k - 1 in self.end_A:
                F_A += self.end_A[k - 1]
                F_b += self.end_b[k - 1]
            S_A = rho * S_A + self.inc_A[k] + (1.0 - rho) * F_A
            S_b = rho * S_b + self.inc_b[k] + (1.0 - rho) * F_b
            self.inc_A[k] = S_A
            Sb_all[k] = S_b
        out = np.empty(t_max)
        eye = np.eye(p)
        for s in range(0, t_max, SOLVE_CHUNK):
            A = self.inc_A[s:s + SOLVE_CHUNK]
            b = Sb_all[s:s + SOLVE_CHUNK]
            lam = np.array([ridge_for(Ak, ridge) for Ak in A])
            M = A + lam[:, None, None] * eye
            try:
                w = np.linalg.solve(M, b[:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:
                w = np.stack([np.linalg.lstsq(Mk, bk, rcond=None)[0] for Mk, bk in zip(M, b)])
            out[s:s + len(A)] = (np.einsum("ki,kij,kj->k", w, A, w)
                                 - 2.0 * np.einsum("ki,ki->k", w, b))
        return out


def trend_task(item: TrendItem) -> TrendResult:
    """Stream every demonstration (in item.paths order) through the accumulators of
    item.abstractions for item.segment; return the error per step."""
    plan = item.plan
    abst = [plan.abstractions[i] for i in item.abstractions]
    accs = [_Accumulator(item.t_max, a.basis.n_basis) for a in abst]
    n_samples = np.zeros(item.t_max, dtype=np.int64)
    for path in item.paths:
        _, df = load_demo(path, plan)
        rows, r = segment_arrays(df, item.segment, plan)
        T = rows.height
        if T == 0:
            continue
        # sum_d min(k + 1, T_d)
        n_samples += np.minimum(np.arange(1, item.t_max + 1), T)
        for a, acc in zip(abst, accs):
            cols, vals = a.basis.band(to_array(rows, list(a.basis.columns)))
            acc.add_demo(cols, vals, r, plan.rho)
    errors = {}
    for a, acc in zip(abst, accs):
        errors[a.name] = acc.errors(plan.rho, item.ridge)
        del acc.inc_A
    return TrendResult(item.segment, errors, n_samples)

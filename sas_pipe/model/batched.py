"""Many ridge solves of weighted sums of the same fold statistics, all at once.

The held-out folds (training = total minus one fold) and the bootstrap draws (the folds
weighted by how often each was drawn) of one (segment, abstraction) are all weighted sums
sum_f m_f A_f, sum_f m_f b_f of its K fold sums, and each needs w = (A + lam I)^-1 b with
lam = ridge x mean(diag A). Two things make them cheap together:

- Only the functions some sample reaches take part. A function no sample of the segment
  touches has a zero row and column in every fold's A and a zero in every b (its feature is
  exactly 0 in every sample), so in every weighted sum its equation is lam w_i = 0: w_i = 0,
  and the other weights are those of the system restricted to the live functions (`live`).
  With RBFs that is 13 to 171 of about 200 functions in the default library (about 80 typically),
  and a factorisation costs the cube of that.
- The systems are stacked and factorised by one batched Cholesky (A + lam I is symmetric
  positive definite for lam > 0), then solved by LAPACK's dpotrs one system at a time (a
  quadratic cost; numpy has no batched triangular solve). A stack that is not positive
  definite (ridge 0 on a singular A) falls back to `ridge_solve` per system, the plain path.

The numbers equal the plain dense LU solve of the full system up to rounding (the factorisation
differs); tests/select/test_batched.py compares them with numpy.linalg.lstsq and ridge_solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sas_pipe.model.linalg import routines
from sas_pipe.model.stats import Stats, ridge_solve

# Bytes of stacked (n, pa, pa) matrices formed at once: bounds the memory of a batch of draws.
STACK_BYTES = 1 << 25


def live(A: np.ndarray) -> np.ndarray:
    """Indices of the functions with a non-zero diagonal in A (a sum of outer products):
    the others have zero rows, columns and right-hand sides in every part of the sum."""
    return np.flatnonzero(np.diagonal(A) > 0)


@dataclass(frozen=True)
class FoldStack:
    """K fold sums of one (segment, abstraction), restricted to `idx`, the live functions of
    their total. A: (K, pa, pa), b: (K, pa), q, sw, trace: (K,), p: the full n_basis (the
    ridge is relative to the mean of all p diagonal entries, as `ridge_for`'s)."""

    idx: np.ndarray
    A: np.ndarray
    b: np.ndarray
    q: np.ndarray
    sw: np.ndarray
    trace: np.ndarray
    p: int

    @classmethod
    def of(cls, folds: list[Stats], total: Stats | None = None) -> FoldStack:
        p = folds[0].A.shape[0]
        if total is None:
            diag = np.sum([np.diagonal(f.A) for f in folds], axis=0)
            idx = np.flatnonzero(diag > 0)
        else:
            idx = live(total.A)
        sub = np.ix_(idx, idx)
        return cls(idx, np.stack([f.A[sub] for f in folds]), np.stack([f.b[idx] for f in folds]),
                   np.array([f.q for f in folds]), np.array([f.sw for f in folds]),
                   np.array([np.trace(f.A) for f in folds]), p)

    def expand(self, w: np.ndarray) -> np.ndarray:
        """Weights over the live functions (..., pa) -> over all p (zeros elsewhere)."""
        out = np.zeros(w.shape[:-1] + (self.p,))
        out[..., self.idx] = w
        return out


def ridge_solves(A: np.ndarray, b: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """w_n = (A_n + lam_n I)^-1 b_n for a stack A (n, q, q), b (n, q), lam (n,): (n, q).

    A is overwritten (it becomes the Cholesky factors' workspace)."""
    n, q = b.shape
    if n == 0 or q == 0:
        return np.zeros((n, q))
    ii = np.arange(q)
    A[:, ii, ii] += lam[:, None]
    try:
        L = np.linalg.cholesky(A)
    except np.linalg.LinAlgError:     # some system not positive definite: each on its own
        A[:, ii, ii] -= lam[:, None]
        return np.stack([ridge_solve(A[k], b[k], float(lam[k])) for k in range(n)])
    W = np.empty((n, q))
    dpotrs = routines().dpotrs
    for k in range(n):
        # L[k].T is the Fortran view of the C-ordered L[k]: the upper factor U = L^T, no copy
        W[k], info = dpotrs(L[k].T, b[k], lower=0)
        if info:
            raise np.linalg.LinAlgError(f"dpotrs info {info}")
    return W


def weighted_solves(st: FoldStack, mult: np.ndarray, ridge: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """For each row m of mult (n, K): the live-function weights of the ridge fit to
    sum_f m_f (A_f, b_f), and its value error w'A_f w - 2 w.b_f on every fold.

    Returns (W (n, pa), per_fold (n, K)); rows whose weighted A has no positive trace (no
    samples) are NaN. Formed and solved in batches of at most STACK_BYTES of matrices."""
    n, K = mult.shape
    pa = len(st.idx)
    W = np.full((n, pa), np.nan)
    per_fold = np.full((n, K), np.nan)
    trace = mult @ st.trace
    ok = np.flatnonzero(trace > 0)
    step = max(1, STACK_BYTES // max(1, 8 * pa * pa))
    Af = st.A.reshape(K, pa * pa)
    for s in range(0, len(ok), step):
        rows = ok[s:s + step]
        m = mult[rows]
        A = (m @ Af).reshape(len(rows), pa, pa)
        W[rows] = ridge_solves(A, m @ st.b, ridge * trace[rows] / st.p)
    Wok = W[ok]
    if len(ok):
        # w'A_f w for every (draw, fold): (K, pa, pa) @ (pa, n) then the dot with w
        AW = np.matmul(st.A, Wok.T)                            # (K, pa, n)
        per_fold[ok] = (np.einsum("fin,ni->nf", AW, Wok) - 2.0 * (Wok @ st.b.T))
    return W, per_fold


def leave_one_out_errors(folds: list[Stats], total: Stats, ridge: float,
                         supports: list[np.ndarray] | None = None) -> np.ndarray:
    """(K,) the value error sum_{samples of f} of the ridge fit to total - f, for every fold f
    with samples (NaN for the others): w'A_f w - 2 w.b_f + q_f with
    w = (A_t - A_f + lam I)^-1 (b_t - b_f), lam = ridge x mean(diag(A_t - A_f)) (`ridge_for`
    of the training sums, which are formed as the total minus the fold, as `Stats.minus`).
    One batched factorisation over the total's live functions; with `supports` (per fold,
    the functions its training folds reach: `stats.fold_supports`), each fold's fit is over
    its own functions, one factorisation each, the ridge the same."""
    if supports is not None:
        return _supported_leave_one_out(folds, total, ridge, supports)
    K = len(folds)
    st = FoldStack.of(folds, total)
    sub = np.ix_(st.idx, st.idx)
    At, bt = total.A[sub], total.b[st.idx]
    use = [f for f in range(K) if folds[f].n > 0]
    out = np.full(K, np.nan)
    if not use:
        return out
    A = At[None] - st.A[use]
    b = bt[None] - st.b[use]
    # the training trace over all p diagonal entries, as ridge_for takes it from the matrix
    diag_t = np.diagonal(total.A)
    scale = np.array([float((diag_t - np.diagonal(folds[f].A)).sum()) / st.p for f in use])
    lam = np.where(scale > 0, ridge * scale, ridge)
    W = ridge_solves(A, b, lam)
    Af = st.A[use]
    out[use] = (np.einsum("ki,kij,kj->k", W, Af, W) - 2.0 * np.einsum("ki,ki->k", W, st.b[use])
                + st.q[use])
    return out


def _supported_leave_one_out(folds: list[Stats], total: Stats, ridge: float,
                             supports: list[np.ndarray]) -> np.ndarray:
    """`leave_one_out_errors`, fold f's fit over the functions supports[f] alone. Folds with
    the same support (most: a fold's support is every function but those it alone reaches)
    share the total's restriction and one batched factorisation: each system is factorised
    on its own (numpy's cholesky loops over the stack), so the same numbers as one by one."""
    out = np.full(len(folds), np.nan)
    p = total.A.shape[0]
    diag_t = np.diagonal(total.A)
    groups: dict[bytes, list[int]] = {}
    for f, fold in enumerate(folds):
        if fold.n > 0:
            idx = np.asarray(supports[f], dtype=np.int64)
            groups.setdefault(idx.tobytes(), []).append(f)
    for members in groups.values():
        idx = np.asarray(supports[members[0]], dtype=np.int64)
        sub = np.ix_(idx, idx)
        At, bt = total.A[sub], total.b[idx]
        Afs = [folds[f].A[sub] for f in members]
        lam = np.empty(len(members))
        for j, f in enumerate(members):
            scale = float((diag_t - np.diagonal(folds[f].A)).sum()) / p
            lam[j] = ridge * scale if scale > 0 else ridge
        W = ridge_solves(np.stack([At - Af for Af in Afs]),
                         np.stack([bt - folds[f].b[idx] for f in members]), lam)
        for j, f in enumerate(members):
            w, fold = W[j], folds[f]
            out[f] = float(w @ Afs[j] @ w - 2.0 * w @ fold.b[idx] + fold.q)
    return out

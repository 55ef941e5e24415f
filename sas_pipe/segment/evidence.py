"""The marginal likelihood P(j, t, q) of CST: Bayesian linear regression, conjugate prior.

A segment's targets y (n,) are modelled as y = Phi w + e, e ~ N(0, s2 I), with the conjugate
normal-inverse-gamma prior

    w | s2 ~ N(0, s2 L^-1)        L = diag(weight_precision, ..., constant_precision)
    s2     ~ InvGamma(noise_shape, noise_scale)

so that w and s2 integrate out in closed form (the evidence is a multivariate Student-t in y):

    log p(y) = -n/2 log(2 pi) - 1/2 log(|L + A| / |L|) + a0 log b0 - a_n log b_n
               + lgamma(a_n) - lgamma(a0)
    A = Phi^T Phi,  b = Phi^T y,  a_n = a0 + n/2,  b_n = b0 + (y.y - b^T (L + A)^-1 b) / 2

Everything depends on the data only through the sufficient statistics A, b, y.y and n, the
same kind of sums as select's Fig. 2 statistics (unweighted: CST weighs every sample alike).
`direct_log_evidence` computes it from whole arrays; `RunningEvidence` keeps it up to date
one sample at a time for many (hypothesis, model) pairs at once, holding P = (L + A)^-1 and
log(|L + A| / |L|) by Sherman-Morrison rank-one updates (O(N^2) per sample instead of a new
O(N^3) factorisation).

A model with no basis functions (N = 0) is the zero-mean "nothing drives it" model used for
the motor columns of inactive programs (sas_pipe.segment.viterbi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import gammaln

LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class RegressionPrior:
    """Hyper-parameters of the conjugate prior (docs/segment.md gives the reasons).

    weight_precision: L's diagonal for the basis functions, in units of 1/s2.
    constant_precision: L's entry for the constant function (last column); small, so a
        segment's offset (its return to the goal) is not penalised.
    noise_shape, noise_scale: a0, b0 of the inverse-gamma prior on the noise variance s2.
    """

    weight_precision: float = 1e-2
    constant_precision: float = 1e-8
    noise_shape: float = 1.0
    noise_scale: float = 1.0

    def precisions(self, n_basis: int, has_constant: bool = True) -> np.ndarray:
        lam = np.full(n_basis, self.weight_precision)
        if has_constant and n_basis:
            lam[-1] = self.constant_precision
        return lam


def evidence_from_stats(logdet_ratio: np.ndarray, quad: np.ndarray, yy: np.ndarray,
                        n: np.ndarray, prior: RegressionPrior) -> np.ndarray:
    """log p(y) from log(|L+A|/|L|), b^T (L+A)^-1 b, y.y and n (all broadcast together)."""
    a0, b0 = prior.noise_shape, prior.noise_scale
    a_n = a0 + 0.5 * n
    # quad <= yy in exact arithmetic (it is the explained part); clip rounding below b0.
    b_n = b0 + 0.5 * np.maximum(yy - quad, 0.0)
    return (-0.5 * n * LOG_2PI - 0.5 * logdet_ratio + a0 * math.log(b0) - a_n * np.log(b_n)
            + gammaln(a_n) - gammaln(a0))


def known_variance_evidence(logdet_ratio: np.ndarray, quad: np.ndarray, yy: np.ndarray,
                            n: np.ndarray, variance: float) -> np.ndarray:
    """log p(y) when the noise variance s2 is known (not integrated out), same weight prior
    w ~ N(0, s2 L^-1): y ~ N(0, s2 (I + Phi L^-1 Phi^T)), so

        log p(y) = -n/2 log(2 pi s2) - 1/2 log(|L + A| / |L|) - (y.y - b^T (L+A)^-1 b) / (2 s2).

    Additive over the samples of a column that no model fits (logdet = quad = 0): splitting
    such a column between two segments changes nothing, whatever its values (unlike the
    unknown-variance evidence above, which rewards a longer segment of a column quieter than
    its prior scale: docs/segment.md, "push->traverse")."""
    resid = np.maximum(yy - quad, 0.0)
    return -0.5 * n * (LOG_2PI + math.log(variance)) - 0.5 * logdet_ratio - resid / (2 * variance)


def direct_log_evidence(Phi: np.ndarray, y: np.ndarray, prior: RegressionPrior,
                        has_constant: bool = True) -> float:
    """log p(y) for one segment from whole arrays: Phi (n, N), y (n,)."""
    Phi = np.asarray(Phi, dtype=np.float64).reshape(len(y), -1)
    y = np.asarray(y, dtype=np.float64)
    lam = prior.precisions(Phi.shape[1], has_constant)
    M = np.diag(lam) + Phi.T @ Phi
    b = Phi.T @ y
    if Phi.shape[1]:
        _, logdet = np.linalg.slogdet(M)
        logdet_ratio = logdet - np.log(lam).sum()
        quad = float(b @ np.linalg.solve(M, b))
    else:
        logdet_ratio, quad = 0.0, 0.0
    return float(evidence_from_stats(np.float64(logdet_ratio), np.float64(quad),
                                     np.float64(y @ y), np.float64(len(y)), prior))


class RunningEvidence:
    """Sufficient statistics of up to K hypotheses x Q models, updated one sample at a time.

    Every model's basis is padded to the same width N with zero functions (a zero column
    changes neither |L+A|/|L| nor b^T (L+A)^-1 b, so padding is exact). Each hypothesis is a
    segment that started at its own step and lives in one of K fixed slots (no arrays are
    re-allocated as hypotheses come and go); all models see the same samples. Several targets
    (columns of Y) can share one design: each gets its own b and y.y (and its own noise
    variance), which is how the motor columns ride along (viterbi.py). Free slots are updated
    too (it is cheaper than gathering the live ones) and reset when reused.

    P: (K, Q, N, N) = (L + A)^-1; logdet: (K, Q) = log(|L+A|/|L|); b: (K, Q, N, C);
    yy: (K, C); n: (K,).
    """

    def __init__(self, lam: np.ndarray, n_targets: int, capacity: int):
        self.lam = np.asarray(lam, dtype=np.float64)            # (Q, N)
        self.Q, self.N = self.lam.shape
        self.C = n_targets
        K = capacity
        self.P = np.zeros((K, self.Q, self.N, self.N))
        self.logdet = np.zeros((K, self.Q))
        self.b = np.zeros((K, self.Q, self.N, self.C))
        self.yy = np.zeros((K, self.C))
        self.n = np.zeros(K)
        self._P0 = np.zeros((self.Q, self.N, self.N))
        idx = np.arange(self.N)
        self._P0[:, idx, idx] = 1.0 / self.lam

    @property
    def K(self) -> int:
        return self.P.shape[0]

    def reset(self, slot: int) -> None:
        """Slot `slot` holds a new segment with no samples yet (the prior's statistics)."""
        self.P[slot] = self._P0
        self.logdet[slot] = 0.0
        self.b[slot] = 0.0
        self.yy[slot] = 0.0
        self.n[slot] = 0.0

    def update(self, phi: np.ndarray, y: np.ndarray) -> None:
        """Add one sample to every slot: phi (Q, N) each model's features, y (C,)."""
        u = np.matmul(self.P, phi[None, :, :, None])[..., 0]   # P phi: (K, Q, N)
        s = 1.0 + np.einsum("qi,kqi->kq", phi, u)               # 1 + phi^T P phi
        u_scaled = u / np.sqrt(s)[..., None]
        self.P -= u_scaled[..., :, None] * u_scaled[..., None, :]
        self.logdet += np.log(s)
        self.b += phi[None, :, :, None] * y[None, None, None, :]
        self.yy += y * y
        self.n += 1.0

    def quad(self) -> np.ndarray:
        """b_c^T P b_c per slot, model and target: (K, Q, C)."""
        Pb = np.matmul(self.P, self.b)
        return np.einsum("kqic,kqic->kqc", self.b, Pb)

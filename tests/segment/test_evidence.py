"""The marginal likelihood against its closed form, and the running statistics against it."""

import math

import numpy as np
from scipy.special import gammaln
from scipy.stats import multivariate_normal, multivariate_t

from sas_pipe.segment.evidence import (
    RegressionPrior,
    RunningEvidence,
    direct_log_evidence,
    evidence_from_stats,
    known_variance_evidence,
)


def test_evidence_is_the_student_t_density_of_the_closed_form():
    rng = np.random.default_rng(0)
    Phi = np.column_stack([rng.standard_normal((7, 2)), np.ones(7)])
    y = rng.standard_normal(7) * 3 + 1
    prior = RegressionPrior(weight_precision=0.5, constant_precision=0.1, noise_shape=2.5,
                            noise_scale=1.7)
    # Integrating w ~ N(0, s2 L^-1) and s2 ~ IG(a0, b0) out of y = Phi w + e gives
    # y ~ Student-t(2 a0, 0, (b0 / a0) (I + Phi L^-1 Phi^T)).
    L_inv = np.diag(1.0 / prior.precisions(3))
    shape = prior.noise_scale / prior.noise_shape * (np.eye(7) + Phi @ L_inv @ Phi.T)
    want = multivariate_t(loc=np.zeros(7), shape=shape, df=2 * prior.noise_shape).logpdf(y)
    assert abs(direct_log_evidence(Phi, y, prior) - want) < 1e-9


def test_no_basis_is_zero_mean_student_t():
    y = np.array([0.3, -1.2, 0.8])
    prior = RegressionPrior(noise_shape=1.5, noise_scale=0.4)
    want = multivariate_t(loc=np.zeros(3), shape=np.eye(3) * 0.4 / 1.5, df=3.0).logpdf(y)
    assert abs(direct_log_evidence(np.zeros((3, 0)), y, prior) - want) < 1e-9


def test_running_updates_match_the_direct_computation_and_padding_is_exact():
    rng = np.random.default_rng(1)
    prior = RegressionPrior(weight_precision=1e-3)
    T = 80
    phi_a = np.column_stack([rng.random((T, 3)), np.ones(T)])
    phi_b = np.column_stack([rng.random((T, 1)), np.ones(T)])
    y = np.cumsum(rng.standard_normal(T))
    N = 4
    feats = np.zeros((2, T, N))
    feats[0], feats[1, :, :2] = phi_a, phi_b
    lam = np.ones((2, N))
    lam[0], lam[1, :2] = prior.precisions(4), prior.precisions(2)
    run = RunningEvidence(lam, 1, capacity=2)
    run.reset(0)
    for t in range(T):
        if t == 30:
            run.reset(1)               # a second hypothesis starting at step 30
        run.update(feats[:, t], y[t:t + 1])
    ev = evidence_from_stats(run.logdet, run.quad()[:, :, 0], run.yy[:, None, 0],
                             run.n[:, None], prior)
    for k, start in enumerate((0, 30)):
        assert abs(ev[k, 0] - direct_log_evidence(phi_a[start:], y[start:], prior)) < 1e-6
        assert abs(ev[k, 1] - direct_log_evidence(phi_b[start:], y[start:], prior)) < 1e-6


def test_known_variance_evidence_is_the_gaussian_density_of_the_closed_form():
    rng = np.random.default_rng(2)
    Phi = np.column_stack([rng.standard_normal((6, 2)), np.ones(6)])
    y = rng.standard_normal(6) * 0.5 + 0.2
    prior = RegressionPrior(weight_precision=0.3, constant_precision=0.05)
    s2 = 0.7
    # w ~ N(0, s2 L^-1) integrated out of y = Phi w + e, e ~ N(0, s2 I), s2 known:
    # y ~ N(0, s2 (I + Phi L^-1 Phi^T)).
    lam = prior.precisions(3)
    want = multivariate_normal(np.zeros(6), s2 * (np.eye(6) + Phi @ np.diag(1 / lam) @ Phi.T)
                               ).logpdf(y)
    M = np.diag(lam) + Phi.T @ Phi
    b = Phi.T @ y
    logdet = np.linalg.slogdet(M)[1] - np.log(lam).sum()
    got = known_variance_evidence(np.float64(logdet), b @ np.linalg.solve(M, b), y @ y,
                                  np.float64(6), s2)
    assert abs(got - want) < 1e-9
    # no basis: independent N(0, s2) samples
    got0 = known_variance_evidence(np.zeros(1), np.zeros(1), y @ y, np.float64(6), s2)
    assert abs(got0[0] - multivariate_normal(np.zeros(6), s2 * np.eye(6)).logpdf(y)) < 1e-9


def test_a_quiet_idle_column_costs_a_split_only_with_the_per_segment_variance():
    """An idle column (no basis) that is exactly zero: with the variance per segment, cutting
    its n samples into n1 + n2 costs lgamma(a0 + n/2) + lgamma(a0) - lgamma(a0 + n1/2) -
    lgamma(a0 + n2/2) nats (about 26 at 109 = 23 + 86, the default world's push->traverse);
    with a known variance it costs nothing."""
    prior = RegressionPrior(noise_shape=1.0, noise_scale=1e-4)

    def seg(n):
        return evidence_from_stats(np.zeros(1), np.zeros(1), np.zeros(1), np.float64(n), prior)

    def known(n):
        return known_variance_evidence(np.zeros(1), np.zeros(1), np.zeros(1), np.float64(n),
                                       1e-4)

    cost = seg(109) - seg(23) - seg(86)
    want = gammaln(1 + 54.5) + gammaln(1) - gammaln(1 + 11.5) - gammaln(1 + 43)
    assert abs(cost[0] - want) < 1e-9 and 25 < want < 27
    assert abs((known(109) - known(23) - known(86))[0]) < 1e-9
    # a column as noisy as its prior scale costs a split only a few nats (the variance's own
    # Occam factor), not tens
    rng = np.random.default_rng(3)
    y = rng.standard_normal(109) * math.sqrt(1e-4)

    def seg_y(v):
        return evidence_from_stats(np.zeros(1), np.zeros(1), np.array([v @ v]),
                                   np.float64(len(v)), prior)[0]

    assert 0 < seg_y(y) - seg_y(y[:23]) - seg_y(y[23:]) < 8

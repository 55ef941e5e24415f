"""The evidence of one given stretch of a demonstration under every model, computed directly.

The search (viterbi.py) keeps running statistics for the hypotheses it holds; this computes,
for any stretch start..end (inclusive) of a loaded demonstration, the same log evidence that
the search gives a segment there (the return and, with motor evidence, the motor columns),
from whole arrays: one Cholesky factorisation per model. It is what the merge of adjacent
segments (consolidate.py) and the diagnostics (studies/segment_strength) need: the
evidence of two neighbouring segments taken as one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sas_pipe.segment.evidence import evidence_from_stats
from sas_pipe.segment.viterbi import ChangepointSettings

if TYPE_CHECKING:  # tables imports the config, which imports this module
    from sas_pipe.segment.tables import DemoData


@dataclass(frozen=True)
class StretchEvidence:
    """log evidence of one stretch under each model q: total = ret + motor (all (Q,)).

    motor_by_column: (Q, C) each motor column's part of `motor` (None without motor
    evidence); residual_var: (Q, 1 + C) the least-squares residual per sample (y.y - b^T
    (L+A)^-1 b) / n of the return and each motor column on q's basis (the diagnostics')."""

    ret: np.ndarray
    motor: np.ndarray
    motor_by_column: np.ndarray | None = None
    residual_var: np.ndarray | None = None

    @property
    def total(self) -> np.ndarray:
        return self.ret + self.motor


def stretch_evidence(d: DemoData, R: np.ndarray, start: int, end: int,
                     cfg: ChangepointSettings) -> StretchEvidence:
    """Evidence of steps start..end (array indices, inclusive) under every model.

    R: the demonstration's return (the search's target). Equal to the search's own figures
    (tested against segment_demo's log_evidence)."""
    sl = slice(start, end + 1)
    n = end - start + 1
    y = R[sl]
    motor = d.motor[sl]
    Q = d.features.shape[0]
    ret = np.empty(Q)
    mot = np.zeros(Q)
    C = d.motor.shape[1]
    by_col = np.zeros((Q, C)) if cfg.motor != "none" else None
    resid = np.zeros((Q, 1 + C if cfg.motor != "none" else 1))
    for q in range(Q):
        Phi = d.features[q, sl, :]
        lam = d.precisions[q]
        M = Phi.T @ Phi + np.diag(lam)
        L = np.linalg.cholesky(M)
        logdet = 2.0 * np.log(np.diag(L)).sum() - np.log(lam).sum()
        targets = np.column_stack([y, motor]) if cfg.motor != "none" else y[:, None]
        z = np.linalg.solve(L, Phi.T @ targets)                   # (N, C)
        quad = (z * z).sum(axis=0)
        yy = (targets * targets).sum(axis=0)
        resid[q] = np.maximum(yy - quad, 0.0) / n
        ret[q] = cfg.return_weight * evidence_from_stats(
            np.float64(logdet), quad[0], yy[0], np.float64(n), cfg.return_prior)
        if cfg.motor == "none":
            continue
        own = d.own[q]
        nm = np.float64(n)
        idle = cfg.motor_evidence(np.zeros(1), np.zeros(1), yy[1:], nm, idle=True)
        if cfg.motor == "policy" and d.motor_features is not None:
            assert d.motor_precisions is not None
            Pm = d.motor_features[q, sl, :]
            lam_m = d.motor_precisions[q]
            Lm = np.linalg.cholesky(Pm.T @ Pm + np.diag(lam_m))
            logdet_m = 2.0 * np.log(np.diag(Lm)).sum() - np.log(lam_m).sum()
            zm = np.linalg.solve(Lm, Pm.T @ motor)
            quad_m = (zm * zm).sum(axis=0)
            resid[q, 1:] = np.maximum(yy[1:] - quad_m, 0.0) / n
            drive = cfg.motor_evidence(np.float64(logdet_m), quad_m, yy[1:], nm)
        elif cfg.motor == "policy":
            drive = cfg.motor_evidence(np.float64(logdet), quad[1:], yy[1:], nm)
        else:  # "active": one free constant per column
            lc = cfg.motor_prior.constant_precision
            s = motor.sum(axis=0)
            drive = cfg.motor_evidence(np.log1p(nm / lc), s * s / (lc + nm), yy[1:], nm)
        by_col[q] = np.where(own, drive, idle)
        mot[q] = float(by_col[q].sum())
    return StretchEvidence(ret, mot, by_col, resid)

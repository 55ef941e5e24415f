"""The evidence of one given stretch of a demonstration under every model, computed directly.

The search (viterbi.py) keeps running statistics for the hypotheses it holds; this computes,
for any stretch start..end (inclusive) of a loaded demonstration, the same log evidence that
the search gives a segment there (the return and, with motor evidence, the motor columns),
from whole arrays: one Cholesky factorisation per model. It is what the merge of adjacent
segments (consolidate.py) and the diagnostics (benchmarks/segment_strength.py) need: the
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
    """log evidence of one stretch under each model q: total = ret + motor (all (Q,))."""

    ret: np.ndarray
    motor: np.ndarray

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
        ret[q] = evidence_from_stats(np.float64(logdet), quad[0], yy[0], np.float64(n),
                                     cfg.return_prior)
        if cfg.motor == "none":
            continue
        own = d.own[q]
        nm = np.float64(n)
        idle = evidence_from_stats(np.zeros(1), np.zeros(1), yy[1:], nm, cfg.motor_prior)
        if cfg.motor == "policy":
            drive = evidence_from_stats(np.float64(logdet), quad[1:], yy[1:], nm,
                                        cfg.motor_prior)
        else:  # "active": one free constant per column
            lc = cfg.motor_prior.constant_precision
            s = motor.sum(axis=0)
            drive = evidence_from_stats(np.log1p(nm / lc), s * s / (lc + nm), yy[1:], nm,
                                        cfg.motor_prior)
        mot[q] = float(np.where(own, drive, idle).sum())
    return StretchEvidence(ret, mot)

"""Online MAP changepoint detection over one demonstration (Fearnhead and Liu 2007, as CST uses it).

A segmentation splits steps 0..T-1 into consecutive segments, each explained by one model q
(an abstraction's basis). Its probability is the product over segments of

    g(length) * p(q) * P(start, end, q)

with g the geometric prior on segment length (g(l) = p (1-p)^(l-1), p = 1 / expected length),
p(q) uniform over the models and P the segment's marginal likelihood (evidence.py). The Viterbi
recursion keeps, for every step t, MAP[t] = the best log probability of steps 0..t-1 ending in
a changepoint just before t; a hypothesis ("particle") is a candidate start s of the segment
running now, weighted by

    MAP[s] + max_q [log p(q) + log P(s, t, q)] + log(1 - G(t - s))       (the segment goes on)

and MAP[t+1] = max over particles and q of MAP[s] + log p(q) + log P(s, t, q) + log g(t-s+1)
(the segment ends at t). Only the `max_particles` best-weighted particles are kept (Fearnhead
and Liu's bound on the hypotheses; we keep the best deterministically instead of resampling, so
a run is reproducible without a seed), so a step costs O(K Q N^2) for K particles, Q models and
N basis functions, and a demonstration O(T K Q N^2) time and O(K Q N^2 + T) memory.

Motor evidence (the extensions, docs/segment.md): besides the return, each segment may also
explain the motor command columns. Under model q the columns of q's motor program are
`policy`: regressed on q's basis (the skill's policy), or `active`: free of the state (one
constant per segment); every other program's columns are zero-mean noise (the program is idle).
The column sets are the same under every model, so the evidences stay comparable.

The extensions' priors on neighbouring segments (a changepoint that keeps the motor program,
or the driving set, costs a penalty more) change only how MAP[t] is kept and extended: one
search, `segment_demo`, with the prior as a small strategy (`_ProgramPrior`, `_DriverPrior`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sas_pipe.segment.evidence import (
    RegressionPrior,
    RunningEvidence,
    evidence_from_stats,
    known_variance_evidence,
)

MOTOR_MODES = ("none", "active", "policy")
MOTOR_VARIANCES = ("segment", "known", "known-idle")
DRIVER_UNITS = ("program", "column")
DRIVER_IDLE = ("set", "penalised")


@dataclass(frozen=True)
class FoundSegment:
    """Steps start..end (inclusive) explained by model `model` (an index)."""

    start: int
    end: int
    model: int
    log_evidence: float


@dataclass(frozen=True)
class ChangepointSettings:
    """The search's settings (built by SegmentConfig.changepoints, which documents them)."""

    max_particles: int
    min_segment_steps: int
    expected_segment_steps: float
    return_prior: RegressionPrior
    motor_prior: RegressionPrior
    motor: str
    motor_variance: str = "segment"
    same_program_penalty: float = 0.0
    driver_penalty: float = 0.0
    driver_active_frac: float = 0.05
    driver_idle: str = "set"
    return_weight: float = 1.0

    def motor_evidence(self, logdet_ratio, quad, yy, n, idle: bool = False):
        """log evidence of motor columns from their statistics. Their noise variance is per
        segment, integrated out under the inverse-gamma prior ("segment"), or known,
        `motor_prior.noise_scale`, for every column ("known") or only for the columns of
        an idle program (`idle`; "known-idle"), whose commands no fit explains."""
        if self.motor_variance == "known" or (idle and self.motor_variance == "known-idle"):
            return known_variance_evidence(logdet_ratio, quad, yy, n,
                                           self.motor_prior.noise_scale)
        return evidence_from_stats(logdet_ratio, quad, yy, n, self.motor_prior)


def _log_geometric(length: np.ndarray, p: float) -> tuple[np.ndarray, np.ndarray]:
    """log g(l) (the segment ends after l steps) and log(1 - G(l)) (it lasts beyond l)."""
    log_g = math.log(p) + (length - 1) * math.log1p(-p)
    log_survive = length * math.log1p(-p)
    return log_g, log_survive


def _targets(y: np.ndarray, motor: np.ndarray | None, own, cfg) -> np.ndarray:
    """The regression targets of every model: the return, and the motor columns when the
    motor evidence is on."""
    if cfg.motor == "none":
        return y[:, None]
    if motor is None or own is None:
        raise ValueError("motor evidence needs the motor columns and their owners")
    return np.column_stack([y, motor])


def segment_demo(y: np.ndarray, phi: np.ndarray, lam: np.ndarray, cfg: ChangepointSettings,
                 motor: np.ndarray | None = None, own: np.ndarray | None = None,
                 program: np.ndarray | None = None, levels: np.ndarray | None = None,
                 groups: list[np.ndarray] | None = None,
                 motor_design: tuple[np.ndarray, np.ndarray] | None = None
                 ) -> list[FoundSegment]:
    """MAP segmentation of one demonstration.

    y: (T,) the return; phi: (Q, T, N) each model's features (zero-padded to N);
    lam: (Q, N) prior precisions; motor: (T, C) scaled motor columns and own: (Q, C) bool,
    which columns belong to model q's program (needed when cfg.motor != "none").
    motor_design: (phi_m (Q, T, M), lam_m (Q, M)), the basis the motor columns are regressed
    on under `policy` when it is not the return's (SegmentConfig.motor_basis "linear": each
    model's state columns and a constant); None: the return's basis.
    Returns the segments in step order.

    The changepoint prior, the one difference between the searches (a small strategy):
    - without `levels`, the same-program penalty (`_ProgramPrior`): program: (Q,) int, model
      q's motor program (any integer labels; needed when cfg.same_program_penalty != 0);
    - with `levels`, the driving-set penalty, cfg.driver_penalty (`_DriverPrior`; docs/
      segment.md, "Extension: a penalty on the driving program"): levels: (T, C) the command
      levels scaled by max(|lo|, |hi|); groups: the column indices of each group (at most 62).
    Either prior keeps MAP[t] per state of the segment ending at t-1 (its program, or its
    driving set), each with a back-pointer (start, model, the state at the start it extends,
    evidence); at penalty 0 either is the single-MAP search exactly. Only the particle bound
    prunes.
    """
    T = len(y)
    Q = phi.shape[0]
    targets = _targets(y, motor, own, cfg)
    run_m = None
    if motor_design is not None and cfg.motor == "policy":
        # the return on its basis, the motor columns on theirs: two sets of statistics
        phi_m, lam_m = motor_design
        run_m = RunningEvidence(lam_m, targets.shape[1] - 1, cfg.max_particles)
        targets_m, targets = targets[:, 1:], targets[:, :1]
    K = cfg.max_particles
    if levels is not None:
        if cfg.same_program_penalty != 0:
            raise ValueError("the driving-set and same-program penalties do not go together")
        prior: _ProgramPrior | _DriverPrior = _DriverPrior(T, K, cfg, levels, groups)
    elif cfg.driver_penalty != 0:
        raise ValueError("the driving-program penalty needs the command levels (levels=, "
                         "groups=)")
    else:
        prior = _ProgramPrior(T, Q, K, cfg.same_program_penalty, program)
    C = targets.shape[1]
    run = RunningEvidence(lam, C, K)
    p_end = 1.0 / cfg.expected_segment_steps
    log_pq = -math.log(Q)
    W = prior.width
    back_start = np.full((T + 1, W), -1, dtype=np.int64)
    back_model = np.full((T + 1, W), -1, dtype=np.int64)
    back_from = np.full((T + 1, W), -1, dtype=np.int64)   # the state at the start it extends
    back_ev = np.full((T + 1, W), np.nan)
    starts = np.full(K, -1, dtype=np.int64)   # each slot's segment start; -1: free
    weight = np.full(K, -np.inf)              # each slot's particle weight after the last step
    sums = np.zeros((K, C))                   # each slot's sum of every target ("active")
    for t in range(T):
        if prior.can_start(t):  # a segment can only start where the previous one may end
            # The new hypothesis takes a free slot, or the slot of the worst particle (the
            # bound on the hypotheses kept: the best K survive).
            free = np.flatnonzero(starts < 0)
            slot = int(free[0]) if len(free) else int(np.argmin(weight))
            run.reset(slot)
            if run_m is not None:
                run_m.reset(slot)
            starts[slot], sums[slot] = t, 0.0
            prior.start(slot, t)
        if run_m is None or cfg.return_weight != 0:   # weight 0: the return's fit is not needed
            run.update(phi[:, t, :], targets[t])
        sums += targets[t]
        if run_m is not None:
            run_m.update(phi_m[:, t, :], targets_m[t])
        live = starts >= 0
        n_seen = run.n if run_m is None else run_m.n
        prefix = prior.prefixes(t, starts, n_seen)                     # (K, Q) or (K, 1)
        ev = _log_evidence(run, sums, cfg, own, run_m)                  # (K, Q)
        length = (t - starts + 1).astype(np.float64)
        log_g, log_survive = _log_geometric(length, p_end)
        base = np.where(live[:, None], ev + log_pq + prefix, -np.inf)
        end = np.where((length >= cfg.min_segment_steps)[:, None], base + log_g[:, None], -np.inf)
        for j, k, q, frm in prior.ends(t, end):
            back_start[t + 1, j], back_model[t + 1, j] = starts[k], q
            back_from[t + 1, j], back_ev[t + 1, j] = frm, ev[k, q]
        weight = np.where(live, base.max(axis=1) + log_survive, -np.inf)
    if not prior.can_start(T):
        raise ValueError(f"{T} steps is shorter than the minimum segment "
                         f"({cfg.min_segment_steps} steps)")
    out = []
    t, j = T, prior.last(T)
    while t > 0:
        s = int(back_start[t, j])
        out.append(FoundSegment(s, t - 1, int(back_model[t, j]), float(back_ev[t, j])))
        t, j = s, int(back_from[t, j])
    return out[::-1]


class _ProgramPrior:
    """The changepoint prior with the same-program penalty: a changepoint whose new segment's
    model has the same motor program as the previous segment's costs `penalty` more.

    MAP[t] is kept per program of the segment that ends at t-1 (MAP[t, p]; column P is the
    start, t = 0, which has no previous program), and a particle started at s holds, for every
    program p' its segment's model may have, the best prefix max_p MAP[s, p] - penalty
    [p == p'] (and which p gave it). The recursion is then exact over (step, program) states.
    With penalty 0 every prefix is max_p MAP[s, p], the single MAP[s] of the search without
    it, so the output is the same."""

    def __init__(self, T: int, Q: int, K: int, penalty: float,
                 program: np.ndarray | None) -> None:
        if program is None:
            if penalty != 0:
                raise ValueError("the same-program penalty needs each model's motor program")
            program = np.zeros(Q, dtype=np.int64)
        _, prog = np.unique(np.asarray(program), return_inverse=True)   # programs 0..P-1
        self.prog = prog.reshape(-1)
        if len(self.prog) != Q:
            raise ValueError(f"program has {len(self.prog)} entries for {Q} models")
        P = self.width = int(self.prog.max()) + 1
        self.Q = Q
        self.members = [np.flatnonzero(self.prog == p) for p in range(P)]
        self.MAP = np.full((T + 1, P + 1), -np.inf)   # column P: the start (no previous segment)
        self.MAP[0, P] = 0.0
        self.order = np.full((T + 1, P + 1), np.iinfo(np.int64).max)  # ties: first (k, q) found
        self.order[0, P] = 0
        self.prefix = np.full((K, P), -np.inf)    # each slot's best prefix per program of its model
        self.prev = np.full((K, P), -1, dtype=np.int64)   # the previous program that gave it
        self.same = np.zeros((P + 1, P))
        self.same[np.arange(P), np.arange(P)] = penalty

    def can_start(self, t: int) -> bool:
        return bool(np.isfinite(self.MAP[t]).any())

    def start(self, slot: int, t: int) -> None:
        # Ties between previous programs go to the one found first (the single-MAP search's
        # argmax), so penalty 0 gives its back-pointers exactly.
        cand = self.MAP[t][:, None] - self.same                           # (P + 1, P)
        best = cand.max(axis=0)
        tied = np.where(cand == best, self.order[t][:, None], np.iinfo(np.int64).max)
        self.prev[slot] = np.argmin(tied, axis=0)
        self.prefix[slot] = best

    def prefixes(self, t: int, starts: np.ndarray, n: np.ndarray) -> np.ndarray:
        return self.prefix[:, self.prog]

    def ends(self, t: int, end: np.ndarray) -> list[tuple[int, int, int, int]]:
        """MAP[t + 1, p] for every program p: (p, slot, model, the previous program)."""
        out = []
        for p, cols in enumerate(self.members):
            sub = end[:, cols]
            k, j = np.unravel_index(int(np.argmax(sub)), sub.shape)
            if np.isfinite(sub[k, j]):
                q = int(cols[j])
                self.MAP[t + 1, p] = sub[k, j]
                self.order[t + 1, p] = k * self.Q + q
                out.append((p, int(k), q, int(self.prev[k, p])))
        return out

    def last(self, T: int) -> int:
        P = self.width
        best = self.MAP[T, :P].max()
        return int(np.argmin(np.where(self.MAP[T, :P] == best, self.order[T, :P],
                                      np.iinfo(np.int64).max)))


def _log_evidence(run: RunningEvidence, sums: np.ndarray, cfg: ChangepointSettings,
                  own: np.ndarray | None, run_m: RunningEvidence | None = None) -> np.ndarray:
    """(K, Q) log evidence of every hypothesis' segment under every model (run_m: the motor
    columns' statistics on their own basis; None: they ride along in `run`)."""
    if run_m is not None and cfg.return_weight == 0:
        ev = np.zeros(run_m.logdet.shape)
        quad = None
    else:
        quad = run.quad()                                             # (K, Q, C)
        n = run.n[:, None]
        ev = cfg.return_weight * evidence_from_stats(run.logdet, quad[:, :, 0],
                                                     run.yy[:, None, 0], n, cfg.return_prior)
    if cfg.motor == "none":
        return ev
    assert own is not None
    if run_m is not None:
        logdet_m, quad_m, yy = run_m.logdet, run_m.quad(), run_m.yy[:, None, :]
        nn = run_m.n[:, None, None]
    else:
        assert quad is not None
        logdet_m, quad_m, yy = run.logdet, quad[:, :, 1:], run.yy[:, None, 1:]
        nn = run.n[:, None, None]
    idle = cfg.motor_evidence(np.zeros(1), np.zeros(1), yy, nn, idle=True)
    if cfg.motor == "policy":
        drive = cfg.motor_evidence(logdet_m[:, :, None], quad_m, yy, nn)
    else:  # "active": one free constant per column, precision constant_precision
        lc = cfg.motor_prior.constant_precision
        s = sums[:, None, 1:]
        drive = cfg.motor_evidence(np.log1p(nn / lc), s * s / (lc + nn), yy, nn)
    motor_ev = np.where(own[None, :, :], drive, idle).sum(axis=2)
    return ev + motor_ev


def driver_signatures(ssq: np.ndarray, n: np.ndarray, groups: list[np.ndarray],
                      frac: float) -> np.ndarray:
    """Each hypothesis' driving set as a bit mask: bit g is set when group g of the command
    levels drives in the segment, i.e. the largest root mean square about zero of its columns
    (levels scaled by max(|lo|, |hi|) of their declared range) exceeds `frac` (select's
    motor_activity rule and threshold, docs/select.md "Eligibility").

    ssq: (K, C) each segment's sum of squared scaled levels; n: (K,) its length.
    Returns (K,) int64."""
    rms2 = ssq / np.maximum(n, 1.0)[:, None]
    sig = np.zeros(len(n), dtype=np.int64)
    for g, cols in enumerate(groups):
        on = rms2[:, cols].max(axis=1) > frac * frac if len(cols) else np.zeros(len(n), bool)
        sig |= on.astype(np.int64) << g
    return sig


class _DriverPrior:
    """The changepoint prior with the driving-set penalty: a changepoint costs
    `cfg.driver_penalty` more when the segments on either side have the same driving set: the
    set of command-level groups (programs, or single columns) that drive in the segment by
    select's activity rule (`driver_signatures`), a function of the segment's commands alone,
    not of the model that explains it.

    With cfg.driver_idle "penalised" a changepoint also costs the penalty when either
    segment's driving set is empty (nothing drives there: no controller of its own, and
    select finds no eligible space for it); with "set" the empty set is a set like another.

    MAP[t] is kept per driving set of the segment ending at t-1. A segment that starts at s
    and has the set D needs only max_D' MAP[s, D'] - penalty [D' penalised next to D]; at most
    two sets D' are penalised next to a given D (D itself and, with "penalised", the empty
    set), so the M = 2 (3 with "penalised") best entries of MAP[s] with different sets give it
    exactly: the best unpenalised entry is among them, and a penalised entry matters only
    when it is the best. So each step keeps M entries, and the recursion is exact over
    (step, driving set)."""

    START = -1                                     # the set "before" the first segment

    def __init__(self, T: int, K: int, cfg: ChangepointSettings, levels: np.ndarray,
                 groups: list[np.ndarray] | None) -> None:
        if groups is None or len(groups) > 62:
            raise ValueError(f"{'no' if groups is None else len(groups)} driving groups; "
                             "1 to 62")
        self.groups, self.cfg, self.K = groups, cfg, K
        self.levels = np.asarray(levels, dtype=np.float64)
        self.idle_rule = cfg.driver_idle == "penalised"
        M = self.width = 3 if self.idle_rule else 2
        # the M best entries per step with different driving sets: value and set
        self.val = np.full((T + 1, M), -np.inf)
        self.sig_of = np.full((T + 1, M), -2, dtype=np.int64)
        self.val[0, 0], self.sig_of[0, 0] = 0.0, self.START
        self.ssq = np.zeros((K, self.levels.shape[1]))   # each slot's sum of squared levels

    def can_start(self, t: int) -> bool:
        return bool(np.isfinite(self.val[t, 0]))

    def start(self, slot: int, t: int) -> None:
        self.ssq[slot] = 0.0

    def prefixes(self, t: int, starts: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Each hypothesis' best prefix for its segment's driving set (ties: the better-ranked
        entry, so penalty 0 takes the best, as the single-MAP search does)."""
        self.ssq += self.levels[t] * self.levels[t]
        s0 = np.maximum(starts, 0)
        self.sig = driver_signatures(self.ssq, n, self.groups, self.cfg.driver_active_frac)
        prev = self.sig_of[s0]                                          # (K, M)
        hit = prev == self.sig[:, None]
        if self.idle_rule:
            hit |= ((prev == 0) | (self.sig[:, None] == 0)) & (prev != self.START)
        cand = self.val[s0] - np.where(hit, self.cfg.driver_penalty, 0.0)
        self.rank = np.argmax(cand, axis=1)
        return cand[np.arange(self.K), self.rank][:, None]

    def ends(self, t: int, end: np.ndarray) -> list[tuple[int, int, int, int]]:
        """The M best entries of MAP[t + 1] with different driving sets: (entry, slot, model,
        the entry of the start it extends)."""
        q_best = np.argmax(end, axis=1)                                # first model on ties
        e_best = end[np.arange(self.K), q_best]
        # per driving set the best hypothesis (first slot on ties), then the M best sets
        entries: dict[int, int] = {}
        for k in np.flatnonzero(np.isfinite(e_best)):
            d = int(self.sig[k])
            if d not in entries or e_best[k] > e_best[entries[d]]:
                entries[d] = int(k)
        ranked = sorted(entries.items(), key=lambda kv: (-e_best[kv[1]], kv[1]))[:self.width]
        out = []
        for r, (d, k) in enumerate(ranked):
            self.val[t + 1, r], self.sig_of[t + 1, r] = e_best[k], d
            out.append((r, k, int(q_best[k]), int(self.rank[k])))
        return out

    def last(self, T: int) -> int:
        return 0

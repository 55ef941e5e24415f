"""Merging adjacent segments of one demonstration that one fit explains (an extension).

The search's changepoints are where the evidence of the return *and* the motor commands asks
for a new segment. Inside a skill the demonstrator's controller changes phase (a new PID
set-point, a saturated command that stops saturating), and every such change of the command
asks for a changepoint as strongly as a skill boundary does (studies/segment_strength).
CST's own criterion for a skill is the value function: a skill ends where one abstraction's
fit of the return stops explaining it. This pass keeps a changepoint only when the chosen part
of the evidence supports it:

    log BF = E(a, q_a) + E(b, q_b) - max_q E(a + b, q)

for adjacent segments a and b (E the log evidence of sas_pipe.segment.direct: `return` its
return part only, `total` return and motor together), and merges, one pair at a time, the
pair with the smallest log BF while it is below `min_log_bf` (0: the Bayes factor says one
fit explains both at least as well). The merged segment takes the model that explains it best
(by the total evidence, as the search chooses models). Greedy, so deterministic.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sas_pipe.segment.direct import StretchEvidence, stretch_evidence
from sas_pipe.segment.merge import JUMP_WINDOW, cut_jumps
from sas_pipe.segment.viterbi import ChangepointSettings, FoundSegment

if TYPE_CHECKING:  # tables imports the config, which imports this module
    from sas_pipe.segment.tables import DemoData

CONSOLIDATE = ("none", "return", "total")


def _part(ev: StretchEvidence, part: str) -> np.ndarray:
    return ev.ret if part == "return" else ev.total


def merge_adjacent(d: DemoData, R: np.ndarray, found: list[FoundSegment],
                   cfg: ChangepointSettings, part: str, min_log_bf: float = 0.0
                   ) -> list[FoundSegment]:
    """`found` (step order, array indices) with adjacent segments merged (module docstring)."""
    if part == "none" or len(found) < 2:
        return list(found)
    if part not in CONSOLIDATE:
        raise ValueError(f"consolidate must be one of {', '.join(CONSOLIDATE)}, not {part!r}")
    spans = [(s.start, s.end) for s in found]
    ev = [stretch_evidence(d, R, a, b, cfg) for a, b in spans]
    joint = [stretch_evidence(d, R, spans[k][0], spans[k + 1][1], cfg)
             for k in range(len(spans) - 1)]

    def bf(k: int) -> float:
        a, b, j = _part(ev[k], part), _part(ev[k + 1], part), _part(joint[k], part)
        qa, qb = int(ev[k].total.argmax()), int(ev[k + 1].total.argmax())
        return float(a[qa] + b[qb] - j.max())

    while len(spans) > 1:
        bfs = [bf(k) for k in range(len(spans) - 1)]
        k = int(np.argmin(bfs))
        if not bfs[k] < min_log_bf:
            break
        spans[k:k + 2] = [(spans[k][0], spans[k + 1][1])]
        ev[k:k + 2] = [joint[k]]
        del joint[k]
        if k > 0:
            joint[k - 1] = stretch_evidence(d, R, spans[k - 1][0], spans[k][1], cfg)
        if k < len(spans) - 1:
            joint[k] = stretch_evidence(d, R, spans[k][0], spans[k + 1][1], cfg)
    out = []
    for (a, b), e in zip(spans, ev):
        q = int(e.total.argmax())
        out.append(FoundSegment(a, b, q, float(e.total[q])))
    return out


def activity(d: DemoData, start: int, end: int) -> float:
    """The largest RMS over steps start..end of a motor level, over max(|lo|, |hi|) of its
    range: nothing drives there when it is below select's activity fraction."""
    assert d.levels is not None
    x = d.levels[start:end + 1]
    return float(np.sqrt((x * x).mean(axis=0)).max()) if x.size else 0.0


def drop_settling(d: DemoData, R: np.ndarray, found: list[FoundSegment],
                  cfg: ChangepointSettings, max_z: float, active_frac: float,
                  noise_sd: float) -> list[FoundSegment]:
    """`found` without the cuts where a command settles into its noise (an extension): a cut
    whose command is continuous (merge.cut_jumps below `max_z`) and after which nothing drives
    (every motor level's RMS over the segment, over max(|lo|, |hi|) of its range, below
    `active_frac`: select's activity rule) is the same law reaching its set-point, not a new
    one; the search cuts there only because an idle program's noise costs no parameters.
    Such a segment joins the one before it, which takes the model that explains the two best
    (by the total evidence, as the search chooses). max_z <= 0 keeps every cut."""
    if max_z <= 0 or len(found) < 2:
        return list(found)
    segs = list(found)
    while True:
        jumps = cut_jumps(d.motor, [s.start for s in segs], [s.end for s in segs], noise_sd)
        hit = next((k for k in range(1, len(segs)) if jumps[k] < max_z
                    and activity(d, segs[k].start, segs[k].end) < active_frac), None)
        if hit is None:
            return segs
        a, b = segs[hit - 1].start, segs[hit].end
        e = stretch_evidence(d, R, a, b, cfg).total
        q = int(e.argmax())
        segs[hit - 1:hit + 1] = [FoundSegment(a, b, q, float(e[q]))]


SMOOTH_WINDOW = 60   # steps each side of a cut that smooth_f looks at (within the two segments)
SMOOTH_JUMP_Z = 5.0  # a jump this large (jumps.jump_z; as command_jumps: no noise makes one)
#                    within JUMP_WINDOW steps keeps a cut


def smooth_f(motor: np.ndarray, start: int, cut: int, end: int, noise_sd: float,
             window: int = SMOOTH_WINDOW) -> float:
    """How much better two straight lines in time, one each side of `cut`, fit the command
    levels over the `window` steps around it (within start..end) than one quadratic: the
    difference of their residual sums of squares over the lines' residual variance (at least
    noise_sd^2), the largest over the levels (chi-square with one degree of freedom when the
    levels are one smooth curve there). A jump or an abrupt change of slope scores high; a cut
    in a smooth curve near 0."""
    w = min(window, cut - start, end - cut + 1)
    if w < 3:
        return float("inf")    # too short to tell: kept
    t = np.arange(-w, w, dtype=np.float64) + 0.5
    Y = motor[cut - w:cut + w]
    quad = np.column_stack([np.ones_like(t), t, t * t])
    lines = np.column_stack([t < 0, (t < 0) * t, t > 0, (t > 0) * t]).astype(np.float64)
    rq = Y - quad @ np.linalg.lstsq(quad, Y, rcond=None)[0]
    rl = Y - lines @ np.linalg.lstsq(lines, Y, rcond=None)[0]
    s2 = np.maximum(noise_sd ** 2, (rl * rl).sum(axis=0) / max(2 * w - 4, 1))
    return float((((rq * rq).sum(axis=0) - (rl * rl).sum(axis=0)) / s2).max(initial=0.0))


def drop_smooth(d: DemoData, R: np.ndarray, found: list[FoundSegment],
                cfg: ChangepointSettings, min_f: float, noise_sd: float) -> list[FoundSegment]:
    """`found` without the cuts at which the commands are one smooth curve (an extension):
    while some cut's `smooth_f` is below `min_f`, the one with the smallest joins its two
    segments, which take the model that explains them best (by the total evidence, as the
    search chooses). A law nonlinear in every abstraction's state (a line follower's
    arctangent) is fitted piecewise by the search's linear laws, which buys cuts at arbitrary
    places along it; a change of law shows as a break. A cut with a level's jump (jump_z over
    SMOOTH_JUMP_Z) within JUMP_WINDOW steps of it, inside its two segments, is kept whatever
    its smooth_f: a short phase's pulse in the window spoils both fits. min_f <= 0 keeps every
    cut."""
    if min_f <= 0 or len(found) < 2:
        return list(found)
    from sas_pipe.segment.jumps import jump_z  # jumps imports merge, as this module does

    jz = np.abs(jump_z(d.motor, noise_sd)).max(axis=1, initial=0.0)

    def f_of(k: int) -> float:
        a, c, b = segs[k - 1].start, segs[k].start, segs[k].end
        near = jz[max(a, c - JUMP_WINDOW):min(b + 1, c + JUMP_WINDOW + 1)]
        if near.size and near.max() > SMOOTH_JUMP_Z:
            return float("inf")
        return smooth_f(d.motor, a, c, b, noise_sd)

    segs = list(found)
    while len(segs) > 1:
        f = [f_of(k) for k in range(1, len(segs))]
        k = int(np.argmin(f)) + 1
        if not f[k - 1] < min_f:
            break
        a, b = segs[k - 1].start, segs[k].end
        e = stretch_evidence(d, R, a, b, cfg).total
        q = int(e.argmax())
        segs[k - 1:k + 1] = [FoundSegment(a, b, q, float(e[q]))]
    return segs

"""Merging the chains of several demonstrations into one chain of skills (CST's chain merging).

Every demonstration's segmentation is a chain of segments that ends at the goal. CST merges
chains from the goal backwards: two segments of different demonstrations are the same skill
when the same abstraction explains both and one regression fits them together better than two
apart. Here each segment's evidence is that of its own return *to the segment's end* (the
skill's own goal, as in skill chaining) on its abstraction's basis, so segments of different
demonstrations are comparable; the test is the log Bayes factor

    log BF = log p(y_a, y_b | one fit) - log p(y_a | fit) - log p(y_b | fit)

from summed sufficient statistics (evidence.py), which is cheap and exact.

The reduce keeps one template chain (a list of skills, goal first, each with the summed
statistics of the segments merged into it) and aligns each demonstration's reversed chain to
it with an order-preserving alignment (Needleman-Wunsch): a pair may match only with the same
abstraction and log BF > merge_min_log_bf; the alignment maximises the number of matches, then
their summed log BF; an unmatched segment becomes a new skill at its place in the chain.
With match_on="motor" (an extension) a pair may also match when only the motor program is
the same (the Bayes factor then cannot be computed across the two bases and counts 0).
With match_on="commands" (an extension, the default) a pair may match when the motor program
is the same, and the alignment ranks matches by the log Bayes factor of the segments' command
levels instead of their returns: every motor level (scaled by its declared range) modelled as
a constant plus noise of unknown variance, one constant for both segments against one each
(`LevelStats`, the conjugate evidence of evidence.py on a constant-only design). It needs no
shared basis, so it compares segments whatever abstraction explains them: two segments of
one controller issue alike commands, and those of two controllers of one program do not.
One fold depends on which chains come first (they make the template), so the stage folds the
chains in several orders, each a rotation of the file order (fold_starts), and takes the
consensus: two segments are one skill when most folds name them alike (consensus). The result
does not depend on the engine; memory holds every chain's statistics and a count per pair of
the folds' distinct labellings of a segment.

Then (join_continuous, an extension) two skills the demonstrations pass from one to the other
with a continuous command (cut_jumps: no level jumps at the cut, as when one controller
enters or leaves saturation or settles to its set-point; by default below a threshold that
grows with the two segments' length, join_limit) in more than half of them take one
name: the segments stay, and each demonstration's names follow its sequence of controllers.
Then (join_occasional, an extension), a skill of the consensus that fewer than a share of the
demonstrations have, next to one common skill of its program in every visit, takes its name:
a cut only a few demonstrations make inside one controller's stretch. Last (align_boundaries,
an extension), each demonstration's cuts are aligned, in order, to the boundaries between
the consensus' common skills, each skill described by the command levels at its entry and
exit; a stretch whose cuts the alignment explains clearly better takes its names (a
demonstration that makes one cut fewer or more than the others no longer shifts its
neighbours' names).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from sas_pipe.segment.evidence import RegressionPrior, evidence_from_stats


@dataclass
class SegmentStats:
    """A, b, y.y, n of one regression (the return to the segment's end on its basis)."""

    A: np.ndarray
    b: np.ndarray
    yy: float
    n: int

    @classmethod
    def of(cls, Phi: np.ndarray, y: np.ndarray) -> SegmentStats:
        return cls(Phi.T @ Phi, Phi.T @ y, float(y @ y), len(y))

    def plus(self, o: SegmentStats) -> SegmentStats:
        return SegmentStats(self.A + o.A, self.b + o.b, self.yy + o.yy, self.n + o.n)

    def log_evidence(self, prior: RegressionPrior) -> float:
        lam = prior.precisions(len(self.b))
        M = self.A + np.diag(lam)
        L = np.linalg.cholesky(M)
        logdet_ratio = 2.0 * np.log(np.diag(L)).sum() - np.log(lam).sum()
        z = np.linalg.solve(L, self.b)
        return float(evidence_from_stats(np.float64(logdet_ratio), np.float64(z @ z),
                                         np.float64(self.yy), np.float64(self.n), prior))


@dataclass
class LevelStats:
    """Per motor level: the sum and the sum of squares of its (scaled) values, and n."""

    s: np.ndarray
    ss: np.ndarray
    n: int

    @classmethod
    def of(cls, levels: np.ndarray) -> LevelStats:
        levels = np.asarray(levels, dtype=np.float64)
        return cls(levels.sum(axis=0), (levels * levels).sum(axis=0), len(levels))

    def plus(self, o: LevelStats) -> LevelStats:
        return LevelStats(self.s + o.s, self.ss + o.ss, self.n + o.n)

    def log_evidence(self, prior: RegressionPrior) -> float:
        """Summed over the levels: each a constant (prior precision constant_precision) plus
        noise of unknown variance (inverse gamma noise_shape, noise_scale)."""
        lc, n = prior.constant_precision, float(self.n)
        ev = evidence_from_stats(np.float64(np.log1p(n / lc)), self.s * self.s / (lc + n),
                                 self.ss, np.float64(n), prior)
        return float(np.sum(ev))


JUMP_WINDOW = 8   # steps each side of a cut whose linear trend gives the level at the cut


def cut_jumps(motor: np.ndarray, starts: list[int], ends: list[int], noise_sd: float,
              window: int = JUMP_WINDOW) -> list[float]:
    """For each segment after the first (index i, row positions in `motor`), how far its
    command levels jump at its start: each level's straight-line fit to the last `window`
    steps of the segment before and the first `window` of this one, both extrapolated to the
    cut (half a step before the first step), and their difference over its standard error;
    the largest over the levels. The residuals' sd (floored at `noise_sd`, the motor
    prior's) sets the error. A controller entering or leaving saturation, or a command
    settling to its set-point, keeps its level continuous (a small value); a new controller,
    set-point or rate moves it in one step (a large one). The first segment gets 0."""
    out = [0.0]
    for i in range(1, len(starts)):
        b = starts[i]
        kl, kr = min(window, b - starts[i - 1]), min(window, ends[i] - b + 1)
        left, right = motor[b - kl:b], motor[b:b + kr]
        (cl, rl, vl), (cr, rr, vr) = _line_at(left, kl - 0.5), _line_at(right, -0.5)
        dof = max(kl + kr - 4, 1)
        res = np.concatenate([rl, rr])
        sd = np.maximum(noise_sd, np.sqrt((res * res).sum(axis=0) / dof))
        z = np.abs(cr - cl) / (sd * np.sqrt(vl + vr))
        out.append(float(z.max()) if z.size else 0.0)
    return out


def _line_at(X: np.ndarray, t0: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares line through X's rows (time 0, 1, ...) evaluated at time t0: the value
    per column, the residuals, and the value's variance per unit noise variance."""
    t = np.arange(len(X), dtype=np.float64) - t0
    A = np.column_stack([np.ones(len(X)), t]) if len(X) > 1 else np.ones((len(X), 1))
    coef, *_ = np.linalg.lstsq(A, X, rcond=None)
    return coef[0], X - A @ coef, float(np.linalg.inv(A.T @ A)[0, 0])


def join_limit(n: int) -> float:
    """The jump below which a cut between segments of n steps together is continuous, with
    the threshold scaled by length: sqrt(2 ln n), about the largest of n standard normal
    jumps (the search puts a cut where the change's evidence peaks among the steps around it,
    so a cut inside one law shows about the largest of its noise jumps): 3.0 at 90 steps,
    3.4 at 300."""
    return float(np.sqrt(2.0 * np.log(max(n, 2))))


def join_continuous(chains: list[tuple[list[int], list[float]]],
                    max_z: float, lengths: list[list[int]] | None = None) -> dict[int, int]:
    """Which merged skills are one controller: each demonstration's chain (its segments'
    skill ids in step order, and the jump at each segment's start, cut_jumps) votes on every
    pair of skills it passes from one to the other; a pair whose cuts are continuous (jump
    below `max_z`, or with `lengths`, each chain's segments' steps, below join_limit of the
    two segments' steps) in more than half the demonstrations that pass it is joined
    (transitively). Returns each skill id's representative (the smallest id of its group);
    max_z <= 0 joins nothing."""
    votes: dict[tuple[int, int], list[int]] = {}
    for c, (ids, jumps) in enumerate(chains):
        for i in range(1, len(ids)):
            if ids[i] != ids[i - 1]:
                key = (min(ids[i - 1], ids[i]), max(ids[i - 1], ids[i]))
                v = votes.setdefault(key, [0, 0])
                limit = (max_z if lengths is None
                         else join_limit(lengths[c][i - 1] + lengths[c][i]))
                v[0] += jumps[i] < limit
                v[1] += 1
    parent = {sid: sid for ids, _ in chains for sid in ids}

    def root(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    if max_z > 0:
        for (a, b), (cont, n) in sorted(votes.items()):
            if 2 * cont > n:
                ra, rb = root(a), root(b)
                parent[max(ra, rb)] = min(ra, rb)
    return {sid: root(sid) for sid in parent}


def join_occasional(chains: list[tuple[list[int], list[float], list[str]]],
                    share: float) -> dict[int, int]:
    """Which skills are an occasional cut inside a neighbour's: each demonstration's chain
    (its segments' skill ids in step order, the jump at each segment's start, cut_jumps, and
    each segment's driving program, "" where nothing drives). A skill found in fewer than
    `share` of the demonstrations joins a neighbour found in at least that share, of the same
    program (a skill's program: its segments' commonest non-empty one; "" matches any), that
    is next to it (just before or just after) in every one of its visits (a visit: a maximal
    run of its segments); of several, the one whose cuts to it have the smallest median jump
    (then the smaller id). Decided on the skills as given (one pass, not transitively over
    joined ones). Returns each skill id's representative; share <= 0 joins nothing."""
    ids_all = {sid for ids, _, _ in chains for sid in ids}
    rep = {sid: sid for sid in ids_all}
    if share <= 0 or not chains:
        return rep
    demos: dict[int, int] = {}
    progs: dict[int, list[str]] = {}
    # per skill, per neighbour: [visits it is next to, the jumps of the cuts between them]
    nbr: dict[int, dict[int, list]] = {}
    n_visits: dict[int, int] = {}
    for ids, jumps, programs in chains:
        for sid in set(ids):
            demos[sid] = demos.get(sid, 0) + 1
        for sid, pr in zip(ids, programs):
            progs.setdefault(sid, []).append(pr)
        i = 0
        while i < len(ids):
            j = i
            while j + 1 < len(ids) and ids[j + 1] == ids[i]:
                j += 1
            sid = ids[i]
            n_visits[sid] = n_visits.get(sid, 0) + 1
            mine = nbr.setdefault(sid, {})
            sides = ([(ids[i - 1], jumps[i])] if i > 0 else []) + \
                    ([(ids[j + 1], jumps[j + 1])] if j + 1 < len(ids) else [])
            for other in {o for o, _ in sides}:
                mine.setdefault(other, [0, []])[0] += 1
            for other, z in sides:
                mine[other][1].append(z)
            i = j + 1

    def program(sid: int) -> str:
        named = [p for p in progs[sid] if p]
        return max(sorted(set(named)), key=named.count) if named else ""

    n = len(chains)
    common = {sid for sid in ids_all if demos[sid] >= share * n}
    for sid in sorted(ids_all - common):
        me = program(sid)
        options = [(float(np.median(zs)), other) for other, (k, zs) in nbr[sid].items()
                   if k == n_visits[sid] and other in common
                   and (me == program(other) or "" in (me, program(other)))]
        if options:
            rep[sid] = min(options)[1]
    return rep


RECURRENT_DEMOS = 2   # a jump inside a skill seen in one demonstration only may be a misnamed cut


def join_recurrent(chains: list[tuple[list[int], list[bool], np.ndarray]],
                   tol: float) -> dict[int, int]:
    """Which skills are one controller whose regime switch recurs (an extension): each
    demonstration's chain (its segments' skill ids in step order; whether the command jumps
    at each segment's start, by join_continuous's rule; and each cut's levels, (S, 2C): the
    mean levels over the last steps before it and the first steps after it, row 0 unused).
    A cut between two skills X and Y that jumps is a *recurrent* switch when cuts that jump
    inside X or inside Y (between two of their segments), in at least RECURRENT_DEMOS
    demonstrations, have the same levels before and after them: every one within `tol`
    (scaled units). Such a jump is
    one the skill's controller makes within its own stretch (a line follower leaving its
    minimum turn rate), not a change of controller. X and Y join when more than half the
    cuts between them (in every demonstration passing between them) are continuous or
    recurrent, as join_continuous joins on continuous ones; repeated on the joined skills
    (their cuts are then inside) until nothing joins. Returns each skill id's
    representative (the smallest id of its group); tol <= 0 joins nothing."""
    parent = {sid: sid for ids, _, _ in chains for sid in ids}

    def root(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    changed = tol > 0
    while changed:
        changed = False
        inside: dict[int, list[tuple[int, np.ndarray]]] = {}   # (demonstration, levels)
        between: dict[tuple[int, int], list[tuple[bool, np.ndarray]]] = {}
        for d, (ids, jumps, at) in enumerate(chains):
            for i in range(1, len(ids)):
                a, b = root(ids[i - 1]), root(ids[i])
                if a == b:
                    if jumps[i]:
                        inside.setdefault(a, []).append((d, at[i]))
                else:
                    between.setdefault((min(a, b), max(a, b)), []).append((jumps[i], at[i]))

        def recurs(x: np.ndarray, twins: list[tuple[int, np.ndarray]]) -> bool:
            return len({d for d, t in twins if np.abs(t - x).max() <= tol}) >= RECURRENT_DEMOS

        for (a, b), cuts in sorted(between.items()):
            twins = inside.get(a, []) + inside.get(b, [])
            ok = sum(not j or recurs(x, twins) for j, x in cuts)
            if 2 * ok > len(cuts):
                parent[b] = a
                changed = True
                break   # the joined skill's cuts are inside it now: count again
    return {sid: root(sid) for sid in parent}


def align_boundaries(groups: list[list[int]], entries: list[np.ndarray],
                     exits: list[np.ndarray], steps: list[list[int]],
                     noise_sd: float, share: float = 0.5, margin: float = 3.0,
                     rounds: int = 5, programs: list[list[str]] | None = None
                     ) -> list[list[int]]:
    """Each demonstration's skills named again by aligning its cuts to the consensus' skill
    boundaries (an extension). `groups`: per demonstration, its segments' skill ids in step
    order (ids numbered along the chain); `entries`, `exits`: per demonstration, (S, C) its
    segments' mean command levels over their first and over their last steps; `steps`: the
    segments' lengths; `programs`: the segments' driving programs ("" where nothing drives),
    a cut between two that differ being always one between runs (a name never covers two).

    The consensus sequence is the skills found in at least `share` of the demonstrations, in
    id order. Each is described at its entry and at its exit, per level, by the mean and sd
    of the levels at the first steps of its visits that begin at a cut and at the last steps
    of those that end at one (the sd's prior: one pseudo-visit at `noise_sd`). A
    demonstration's chain is cut into runs of segments, each run a span a..b of the
    consensus (a <= b, the spans in order, the first from its first skill, the last to its
    last), maximising the summed log likelihood ratio, at every cut between two runs, of the
    levels before it under b's exit and of those after it under the next run's entry, each
    against the pooled levels of all cuts; a cut inside a run scores 0. A run takes the
    skill of its span with the most steps (median over its visits): a demonstration that
    does not make a cut the others make is named by the longer skill, one that makes an
    extra cut keeps one name across it. The names change only in a stretch of segments
    (between two segments both namings agree on) whose cuts the alignment scores higher by
    more than `margin` nats, or whose runs change at the same cuts as its names (only a
    run's name differs): where the consensus' names place a boundary elsewhere and explain
    the cuts about as well (a boundary the others' levels could place at several of its
    cuts), they stay. Repeated
    with the new names' visits until nothing changes (at most `rounds` times). A
    demonstration whose names revisit a skill of the consensus or leave its order keeps
    them. margin = inf changes nothing."""
    n = len(groups)
    out = [list(g) for g in groups]
    if not np.isfinite(margin) or not any(len(e) > 1 for e in entries):   # inf: off; no cut
        return out
    # the pooled levels at every cut (the null of _llr): the same in every round
    pin = np.concatenate([e[1:] for e in entries])
    pout = np.concatenate([e[:-1] for e in exits])
    mu_in, sd_in = pin.mean(axis=0), np.sqrt(pin.var(axis=0) + noise_sd ** 2)
    mu_out, sd_out = pout.mean(axis=0), np.sqrt(pout.var(axis=0) + noise_sd ** 2)
    for _ in range(rounds):
        counts: dict[int, int] = {}
        for gs in out:
            for g in set(gs):
                counts[g] = counts.get(g, 0) + 1
        seq = sorted(g for g, c in counts.items() if c >= share * n)
        if len(seq) < 2:
            return out
        place = {g: i for i, g in enumerate(seq)}
        K = len(seq)
        steps_of: list[list[int]] = [[] for _ in seq]
        ins: list[list[np.ndarray]] = [[] for _ in seq]
        outs: list[list[np.ndarray]] = [[] for _ in seq]
        for gs, en_d, ex_d, st in zip(out, entries, exits, steps):
            for i, j, g in _visits(gs):
                if g not in place:
                    continue
                k = place[g]
                steps_of[k].append(sum(st[i:j + 1]))
                if i > 0:
                    ins[k].append(en_d[i])
                if j + 1 < len(gs):
                    outs[k].append(ex_d[j])
        longest = [float(np.median(v)) if v else 0.0 for v in steps_of]
        new = []
        for d, (gs, en_d, ex_d) in enumerate(zip(out, entries, exits)):
            vis = _visits(gs)
            runs = [g for _, _, g in vis if g in place]
            if len(gs) < 2 or any(place[b] <= place[a] for a, b in pairwise(runs)):
                new.append(gs)
                continue
            m = len(gs) - 1   # cuts
            # per cut: the exit score of every skill (levels before) and the entry score
            ex = np.stack([_llr(ex_d[:-1], outs[k], mu_out, sd_out, noise_sd)
                           for k in range(K)], axis=1)
            en = np.stack([_llr(en_d[1:], ins[k], mu_in, sd_in, noise_sd) for k in range(K)],
                          axis=1)
            prs = programs[d] if programs is not None else [""] * len(gs)
            must = np.array([bool(a and b and a != b) for a, b in pairwise(prs)], dtype=bool)
            spans = _spans(ex, en, m, K, must)
            if spans is None:   # no cutting keeps the programs apart: the names stay
                new.append(gs)
                continue
            # per cut, the score of the names' own boundaries and of the alignment's
            orig, best = np.zeros(m), np.zeros(m)
            moved = np.zeros(m, dtype=bool)   # the alignment's runs change at the cut
            for (_, j, g), nxt in pairwise(vis):
                if g in place and nxt[2] in place:   # a cut next to a rare skill counts 0
                    orig[j] = ex[j, place[g]] + en[j, place[nxt[2]]]
            named, c = [], -1
            for (a, b, cnt), nxt in zip(spans, spans[1:] + [None]):
                g = max(range(a, b + 1), key=lambda k: (longest[k], -k))
                named.extend([seq[g]] * cnt)
                c += cnt
                if nxt is not None:
                    best[c], moved[c] = ex[c, b] + en[c, nxt[0]], True
            # the names change only in a stretch (between two segments both agree on) whose
            # runs change at the cuts its names change at (only a run's name differs), or
            # whose alignment explains its cuts better by more than the margin
            keep = list(gs)
            same = [gs[i] == named[i] for i in range(len(gs))]
            i = 0
            while i < len(gs):
                if same[i]:
                    i += 1
                    continue
                j = i
                while j + 1 < len(gs) and not same[j + 1]:
                    j += 1
                lo, hi = max(i - 1, 0), min(j, m - 1)   # the cuts around segments i..j
                changes = np.array([gs[c] != gs[c + 1] for c in range(lo, hi + 1)])
                if (np.array_equal(changes, moved[lo:hi + 1])
                        or (best[lo:hi + 1] - orig[lo:hi + 1]).sum() > margin):
                    keep[i:j + 1] = named[i:j + 1]
                i = j + 1
            new.append(keep)
        if new == out:
            break
        out = new
    return out


def _visits(gs: list[int]) -> list[tuple[int, int, int]]:
    """The maximal runs of one skill in a chain: (first index, last index, skill)."""
    out, i = [], 0
    while i < len(gs):
        j = i
        while j + 1 < len(gs) and gs[j + 1] == gs[i]:
            j += 1
        out.append((i, j, gs[i]))
        i = j + 1
    return out


def _llr(x: np.ndarray, samples: list[np.ndarray], mu0: np.ndarray, sd0: np.ndarray,
         noise_sd: float) -> np.ndarray:
    """Per row of x, the log likelihood ratio (summed over the columns) of the samples'
    normal (mean, sd with one pseudo-sample at noise_sd) against the pooled one; -inf with
    fewer than 2 samples."""
    if len(samples) < 2:
        return np.full(len(x), -np.inf)
    s = np.asarray(samples)
    mu = s.mean(axis=0)
    sd = np.sqrt((((s - mu) ** 2).sum(axis=0) + noise_sd ** 2) / len(s))
    return (-0.5 * ((x - mu) / sd) ** 2 - np.log(sd)
            + 0.5 * ((x - mu0) / sd0) ** 2 + np.log(sd0)).sum(axis=1)


def _spans(ex: np.ndarray, en: np.ndarray, m: int, K: int,
           must: np.ndarray | None = None) -> list[tuple[int, int, int]] | None:
    """The best cutting of a chain of m + 1 segments into runs, each a span a..b of the K
    consensus skills in order, the first beginning at skill 0 and the last ending at K - 1:
    a cut between two runs scores the first's exit ex[c, b] plus the next's entry en[c, a']
    (a' > b); a cut inside a run scores 0, and is not allowed where `must` (a cut between
    two driving programs). Returns (a, b, number of segments) per run; None when no cutting
    scores above -inf."""
    g = np.full((m + 1, K), -np.inf)
    g[0, 0] = 0.0
    kind = np.zeros((m + 1, K), dtype=np.int8)    # 1: a run began at this segment
    pa = np.zeros((m + 1, K), dtype=np.int64)
    pb = np.zeros((m + 1, K), dtype=np.int64)
    for c in range(m):
        g[c + 1] = -np.inf if must is not None and must[c] else g[c]
        best, arg = -np.inf, 0
        for b in range(K - 1):
            if g[c, b] > best:
                best, arg = g[c, b], b
            if not np.isfinite(best) or not np.isfinite(ex[c, b]):
                continue
            v = best + ex[c, b] + en[c, b + 1:]
            better = np.flatnonzero(v > g[c + 1, b + 1:]) + b + 1
            g[c + 1, better] = v[better - b - 1]
            kind[c + 1, better], pa[c + 1, better], pb[c + 1, better] = 1, arg, b
    if not np.isfinite(g[m]).any():
        return None
    a, b_end, count, runs = int(np.argmax(g[m])), K - 1, 0, []
    for i in range(m, 0, -1):
        count += 1
        if kind[i, a]:
            runs.append((a, b_end, count))
            a, b_end, count = int(pa[i, a]), int(pb[i, a]), 0
    runs.append((a, b_end, count + 1))
    return runs[::-1]


CONSENSUS_FOLDS = 20   # the most folds the consensus runs (each a rotation of the file order)


def fold_starts(n: int, folds: int = CONSENSUS_FOLDS) -> list[int]:
    """The rotations of the file order the consensus folds the n chains in (the index of the
    chain folded first): every chain first once, or `folds` evenly spaced ones."""
    return list(range(n)) if n <= folds else sorted({i * n // folds for i in range(folds)})


def consensus(labels: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """One skill per group of segments that most folds put together. `labels` (F, G): each
    fold's skill (any int) of every segment of every chain; `positions` (G,): each segment's
    place in its chain, 0 (first) to 1 (last). Two segments are one skill when they share a
    label in more than half of the folds (transitively). Returns each segment's group, the
    groups numbered by their mean position, then by their first segment."""
    F, G = labels.shape
    # segments every fold labels alike are counted once: a count per pair of distinct columns
    kinds, kind = np.unique(labels.T, axis=0, return_inverse=True)
    together = np.zeros((len(kinds), len(kinds)), dtype=np.int32)
    for row in kinds.T:
        together += row[:, None] == row[None, :]
    _, joined = connected_components(csr_matrix(2 * together > F), directed=False)
    n, comp = int(joined.max()) + 1 if G else 0, joined[kind.ravel()]
    mean = np.bincount(comp, positions, n) / np.bincount(comp, minlength=n)
    first = np.full(n, G)
    np.minimum.at(first, comp, np.arange(G))
    rank = np.empty(n, dtype=np.int64)
    rank[sorted(range(n), key=lambda c: (mean[c], first[c]))] = np.arange(n)
    return rank[comp]


@dataclass
class Skill:
    abstraction: str
    motor: str
    stats: SegmentStats      # summed over its members explained by `abstraction`
    members: int = 1
    levels: LevelStats | None = None   # summed over every member (match_on="commands")


@dataclass
class ChainMerger:
    """The reduce: fold demonstrations' chains (in order) into one template, goal first."""

    prior: RegressionPrior
    min_log_bf: float = 0.0
    match_on: str = "abstraction"    # "motor", "commands": the same motor program suffices
    levels_prior: RegressionPrior | None = None   # the command levels' prior ("commands")
    skills: list[Skill] = field(default_factory=list)   # goal first
    ids: list[int] = field(default_factory=list)        # stable id of each template skill
    next_id: int = 0

    def add(self, chain: list[tuple[str, SegmentStats]],
            motors: list[str] | None = None,
            levels: list[LevelStats] | None = None) -> list[int]:
        """Align one demonstration's chain (step order: (abstraction, statistics) per segment,
        each segment's motor program, and with match_on="commands" its command levels'
        statistics) and return each segment's skill id."""
        motors = motors if motors is not None else [""] * len(chain)
        commands = self.match_on == "commands"
        if commands and (levels is None or len(levels) != len(chain)):
            raise ValueError("match_on='commands' needs every segment's command levels")
        lp = self.levels_prior or self.prior
        rev = chain[::-1]
        rev_motor = motors[::-1]
        rev_levels = levels[::-1] if levels is not None else [None] * len(chain)
        n, m = len(rev), len(self.skills)
        if commands:
            ev_seg = [lv.log_evidence(lp) for lv in rev_levels]
            ev_sk = [k.levels.log_evidence(lp) for k in self.skills]
        else:
            ev_seg = [s.log_evidence(self.prior) for _, s in rev]
            ev_sk = [k.stats.log_evidence(self.prior) for k in self.skills]
        # score[i, j]: (matches, summed log BF) of the best alignment of rev[:i], skills[:j]
        big = 1e6
        score = np.zeros((n + 1, m + 1))
        move = np.zeros((n + 1, m + 1), dtype=np.int8)   # 0 diag match, 1 skip seg, 2 skip skill
        bf = np.full((n, m), -np.inf)
        for i, (name, st) in enumerate(rev):
            for j, k in enumerate(self.skills):
                if commands:
                    # an idle segment ("": nothing drives) has no program to tell: it may
                    # join any skill (a skill made of idle segments takes only idle ones)
                    if k.motor == rev_motor[i] or rev_motor[i] == "":
                        val = k.levels.plus(rev_levels[i]).log_evidence(lp) - ev_sk[j] - ev_seg[i]
                        if val > self.min_log_bf:
                            bf[i, j] = val
                elif k.abstraction == name:
                    val = k.stats.plus(st).log_evidence(self.prior) - ev_sk[j] - ev_seg[i]
                    if val > self.min_log_bf:
                        bf[i, j] = val
                elif self.match_on == "motor" and k.motor == rev_motor[i]:
                    bf[i, j] = 0.0   # no joint fit across two bases: a match, nothing more
        score[1:, 0], move[1:, 0] = 0.0, 1
        score[0, 1:], move[0, 1:] = 0.0, 2
        for i in range(1, n + 1):
            for j in range(1, m + 1):
                options = [score[i - 1, j - 1] + big + bf[i - 1, j - 1]
                           if np.isfinite(bf[i - 1, j - 1]) else -np.inf,
                           score[i - 1, j], score[i, j - 1]]
                move[i, j] = int(np.argmax(options))
                score[i, j] = options[move[i, j]]
        pairs: dict[int, int] = {}
        i, j = n, m
        while i > 0 or j > 0:
            mv = move[i, j]
            if mv == 0:
                pairs[i - 1] = j - 1
                i, j = i - 1, j - 1
            elif mv == 1:
                i -= 1
            else:
                j -= 1
        # Rebuild the template in order: matched skills absorb their segment; a segment left
        # unmatched becomes a new skill placed after the last template skill before it.
        out_ids = [0] * n
        new_skills: list[Skill] = []
        new_ids: list[int] = []
        j = 0
        for i in range(n):
            if i in pairs:
                while j < pairs[i]:
                    new_skills.append(self.skills[j])
                    new_ids.append(self.ids[j])
                    j += 1
                k = self.skills[j]
                joint = k.stats.plus(rev[i][1]) if k.abstraction == rev[i][0] else k.stats
                lv = k.levels.plus(rev_levels[i]) if commands else None
                new_skills.append(Skill(k.abstraction, k.motor, joint, k.members + 1, lv))
                new_ids.append(self.ids[j])
                out_ids[i] = self.ids[j]
                j += 1
            else:
                new_skills.append(Skill(rev[i][0], rev_motor[i], rev[i][1], 1, rev_levels[i]))
                new_ids.append(self.next_id)
                out_ids[i] = self.next_id
                self.next_id += 1
        new_skills.extend(self.skills[j:])
        new_ids.extend(self.ids[j:])
        self.skills, self.ids = new_skills, new_ids
        return out_ids[::-1]

    def names(self, joined: dict[int, int] | None = None) -> dict[int, str]:
        """Skill id -> name, numbered in chain order from the start (skill-00 first); with
        `joined` (join_continuous) every id takes its group's name, the groups numbered by
        their first member along the chain."""
        joined = joined or {}
        order = list(dict.fromkeys(joined.get(sid, sid) for sid in self.ids[::-1]))
        width = max(2, len(str(len(order) - 1)))
        name = {g: f"skill-{i:0{width}d}" for i, g in enumerate(order)}
        return {sid: name[joined.get(sid, sid)] for sid in self.ids}

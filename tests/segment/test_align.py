"""The names' alignment to the consensus' skill boundaries (merge.align_boundaries)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sas_pipe.errors import ConfigError
from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.merge import _spans, align_boundaries

# three skills, each with its own command levels at its entry and at its exit, and a length
ENTRY = {0: (0.0, 0.0), 1: (0.0, 1.0), 2: (2.0, 2.0)}
EXIT = {0: (1.0, 0.0), 1: (1.0, 1.0), 2: (3.0, 3.0)}
STEPS = {0: 50, 1: 20, 2: 40}


def _chain(parts, rng):
    """One demonstration: per segment, (the skill whose entry it begins with, the skill whose
    exit it ends with, steps); a None side is a cut inside a skill (levels (0.5, 0.5))."""
    mid = (0.5, 0.5)
    en = np.array([ENTRY[a] if a is not None else mid for a, _, _ in parts])
    ex = np.array([EXIT[b] if b is not None else mid for _, b, _ in parts])
    return (en + rng.normal(0, 0.01, en.shape), ex + rng.normal(0, 0.01, ex.shape),
            [n for _, _, n in parts])


def _data(extra):
    rng = np.random.default_rng(0)
    chains = [_chain([(k, k, STEPS[k]) for k in range(3)], rng) for _ in range(6)]
    groups = [[0, 1, 2] for _ in range(6)]
    for parts, names in extra:
        chains.append(_chain(parts, rng))
        groups.append(names)
    return groups, [c[0] for c in chains], [c[1] for c in chains], [c[2] for c in chains]


def test_a_missing_cut_takes_the_longer_skill():
    # one segment from skill 0's entry to skill 1's exit, named 1 (the shorter): renamed 0
    groups, en, ex, st = _data([([(0, 1, 70), (2, 2, 40)], [1, 2])])
    out = align_boundaries(groups, en, ex, st, noise_sd=0.01)
    assert out[:6] == groups[:6]
    assert out[6] == [0, 2]


def test_an_extra_cut_keeps_one_name_and_the_neighbours_theirs():
    # skill 1 cut in two, the names shifted by one after the extra cut: one name across it
    groups, en, ex, st = _data([([(0, 0, 50), (1, None, 10), (None, 1, 10), (2, 2, 40)],
                                 [0, 1, 2, 2])])
    out = align_boundaries(groups, en, ex, st, noise_sd=0.01)
    assert out[6] == [0, 1, 1, 2]


def test_the_margin_keeps_names_and_a_revisit_is_left_alone():
    groups, en, ex, st = _data([([(0, 1, 70), (2, 2, 40)], [1, 2])])
    assert align_boundaries(groups, en, ex, st, noise_sd=0.01, margin=np.inf) == groups
    # a demonstration whose names revisit a skill keeps them
    groups, en, ex, st = _data([([(0, 0, 50), (1, 1, 20), (0, 0, 10), (2, 2, 40)],
                                 [0, 1, 0, 2])])
    assert align_boundaries(groups, en, ex, st, noise_sd=0.01)[6] == [0, 1, 0, 2]


def test_names_already_aligned_do_not_move():
    groups, en, ex, st = _data([])
    assert align_boundaries(groups, en, ex, st, noise_sd=0.01) == groups


def _brute(ex, en, m, K):
    """Every cutting of m + 1 segments into runs with spans in order, the first from 0 and
    the last to K - 1: the best score."""
    best = -np.inf
    for mask in itertools.product([0, 1], repeat=m):
        cuts = [c for c in range(m) if mask[c]]
        r = len(cuts) + 1
        for ends in itertools.combinations_with_replacement(range(K), 2 * r):
            a, b = list(ends[0::2]), list(ends[1::2])
            if a[0] != 0 or b[-1] != K - 1 or any(x > y for x, y in zip(a, b)):
                continue
            if any(b[i] >= a[i + 1] for i in range(r - 1)):
                continue
            best = max(best, sum(ex[c, b[i]] + en[c, a[i + 1]] for i, c in enumerate(cuts)))
    return best


@pytest.mark.parametrize("seed", range(6))
def test_spans_are_the_best_cutting(seed):
    rng = np.random.default_rng(seed)
    m, K = 4, 4
    ex, en = rng.normal(0, 3, (m, K)), rng.normal(0, 3, (m, K))
    runs = _spans(ex, en, m, K)
    assert sum(c for _, _, c in runs) == m + 1
    assert runs[0][0] == 0 and runs[-1][1] == K - 1
    assert all(a <= b for a, b, _ in runs)
    assert all(r[1] < s[0] for r, s in itertools.pairwise(runs))
    score, c = 0.0, -1
    for r, s in itertools.pairwise(runs):
        c += r[2]
        score += ex[c, r[1]] + en[c, s[0]]
    assert score == pytest.approx(_brute(ex, en, m, K))


@pytest.mark.parametrize("bad", [-1.0, float("nan"), True, "3"])
def test_a_bad_margin_is_rejected(bad):
    with pytest.raises(ConfigError, match="merge_align_margin"):
        SegmentConfig(merge_align_margin=bad)


def test_a_cut_between_two_driving_programs_always_ends_a_run():
    ex, en = np.full((1, 2), -5.0), np.full((1, 2), -5.0)
    assert _spans(ex, en, 1, 2) == [(0, 1, 2)]
    assert _spans(ex, en, 1, 2, np.array([True])) == [(0, 0, 1), (1, 1, 1)]
    assert _spans(ex, en, 1, 1, np.array([True])) is None   # one skill: no cutting fits
    # a chain whose one segment spans skills 0 and 1 of one program, 2 of another: the names
    # of the two programs' segments stay apart however badly the cut fits
    groups, en, ex, st = _data([([(0, 1, 70), (None, None, 40)], [0, 1])])
    progs = [["a", "a", "b"]] * 6 + [["a", "b"]]
    out = align_boundaries(groups, en, ex, st, noise_sd=0.01, programs=progs)
    assert out[6][0] != out[6][1]

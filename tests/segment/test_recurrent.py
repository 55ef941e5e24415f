"""Skills passed between with a jump their own stretches make too (join_recurrent)."""

import numpy as np
import pytest

from sas_pipe.errors import ConfigError
from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.merge import join_recurrent

# the levels around a cut (before ++ after), two levels: a turn leaving its minimum rate
EXIT = [0.3, -0.15, 0.3, 0.0]
SWAP = [0.3, -0.15, 0.3, 0.15]     # another switch of the same controller
SET = [0.0, 0.2, 0.0, 0.6]         # a new set-point


def chain(ids, jumps, cuts):
    """A demonstration: skill ids, whether each cut jumps, the levels around each cut."""
    at = np.zeros((len(ids), 4))
    for i, c in enumerate(cuts, start=1):
        at[i] = c
    return list(ids), [False, *jumps], at


def noisy(levels, seed):
    return np.asarray(levels) + 0.003 * np.random.default_rng(seed).standard_normal(4)


def test_a_jump_that_recurs_inside_a_skill_joins_its_neighbour():
    # skill 0 -> 1 jumps in all three demonstrations; two of them make the same jump inside
    # skill 0 (before and after within 0.03): the jump is 0's own regime switch, 0 and 1 join;
    # 1 -> 2 jumps to a new set-point, never seen inside either: 2 stays
    chains = [chain([0, 0, 1, 2], [True, True, True],
                    [noisy(EXIT, 1), noisy(EXIT, 2), noisy(SET, 3)]),
              chain([0, 0, 1, 2], [True, True, True],
                    [noisy(EXIT, 4), noisy(EXIT, 5), noisy(SET, 6)]),
              chain([0, 1, 2], [True, True], [noisy(EXIT, 7), noisy(SET, 8)])]
    assert join_recurrent(chains, 0.03) == {0: 0, 1: 0, 2: 2}
    assert join_recurrent(chains, 0.0) == {0: 0, 1: 1, 2: 2}     # off
    assert join_recurrent(chains, 0.001) == {0: 0, 1: 1, 2: 2}   # within the noise only


def test_a_jump_seen_inside_in_one_demonstration_only_is_not_a_regime_switch():
    # the same, but only the first demonstration's skill 0 holds the jump (one misnamed cut)
    chains = [chain([0, 0, 1], [True, True], [noisy(EXIT, 1), noisy(EXIT, 2)]),
              chain([0, 1], [True], [noisy(EXIT, 4)]),
              chain([0, 1], [True], [noisy(EXIT, 7)])]
    assert join_recurrent(chains, 0.03) == {0: 0, 1: 1}
    # another switch inside 0 (SWAP) is no twin of EXIT: the levels after it differ
    chains[1] = chain([0, 0, 1], [True, True], [noisy(SWAP, 5), noisy(EXIT, 4)])
    assert join_recurrent(chains, 0.03) == {0: 0, 1: 1}
    chains[1] = chain([0, 0, 1], [True, True], [noisy(EXIT, 5), noisy(EXIT, 4)])
    assert join_recurrent(chains, 0.03) == {0: 0, 1: 0}


def test_continuous_cuts_count_with_recurrent_ones_and_joins_repeat_on_the_joined_skills():
    # 0 -> 1: continuous in one demonstration, a jump with no twin in two: stays apart.
    # 1 -> 2: a jump whose twin is inside 2 in two demonstrations: joins; then the joined
    # skill holds 1's cuts, so 0 -> 1 is counted again with them inside (0 -> 1's jumps are
    # the same as the 1 -> 2 ones): all three join
    chains = [chain([0, 1, 2, 2], [False, True, True],
                    [noisy(SET, 1), noisy(EXIT, 2), noisy(EXIT, 3)]),
              chain([0, 1, 2, 2], [True, True, True],
                    [noisy(EXIT, 4), noisy(EXIT, 5), noisy(EXIT, 6)]),
              chain([0, 1, 2], [True, True], [noisy(EXIT, 7), noisy(SET, 8)])]
    assert join_recurrent(chains, 0.03) == {0: 0, 1: 0, 2: 0}
    # without the twins inside 2, nothing joins
    chains[0] = chain([0, 1, 2], [False, True], [noisy(SET, 1), noisy(EXIT, 2)])
    chains[1] = chain([0, 1, 2], [True, True], [noisy(EXIT, 4), noisy(EXIT, 5)])
    assert join_recurrent(chains, 0.03) == {0: 0, 1: 1, 2: 2}


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), True, "3"])
def test_a_bad_tolerance_is_rejected(bad):
    with pytest.raises(ConfigError, match="merge_recurrent_sd"):
        SegmentConfig(merge_recurrent_sd=bad)

"""Chain merging: alignment from the goal backwards, same abstraction only."""

import numpy as np
import pytest

from sas_pipe.segment.evidence import RegressionPrior
from sas_pipe.segment.merge import ChainMerger, SegmentStats


def stats(seed: int) -> SegmentStats:
    rng = np.random.default_rng(seed)
    Phi = np.column_stack([rng.random((30, 2)), np.ones(30)])
    return SegmentStats.of(Phi, rng.standard_normal(30))


def test_an_extra_segment_at_the_start_becomes_its_own_skill():
    m = ChainMerger(RegressionPrior())
    first = m.add([("A", stats(0)), ("B", stats(1)), ("C", stats(2))])
    second = m.add([("D", stats(3)), ("A", stats(4)), ("B", stats(5)), ("C", stats(6))])
    assert second[1:] == first
    assert second[0] not in first
    names = m.names()
    assert [names[i] for i in second] == ["skill-00", "skill-01", "skill-02", "skill-03"]


def test_different_abstractions_never_merge_and_order_is_kept():
    m = ChainMerger(RegressionPrior())
    first = m.add([("A", stats(0)), ("B", stats(1))])
    second = m.add([("B", stats(2)), ("A", stats(3))])
    # Aligning B with B and A with A would cross: at most one of them may merge.
    assert len(set(first) & set(second)) == 1


def test_a_threshold_on_the_bayes_factor_blocks_a_bad_fit():
    m = ChainMerger(RegressionPrior(), min_log_bf=1e9)
    first = m.add([("A", stats(0))])
    second = m.add([("A", stats(1))])
    assert first != second


def test_merging_on_the_motor_program_joins_different_abstractions_of_one_program():
    m = ChainMerger(RegressionPrior(), match_on="motor")
    first = m.add([("A", stats(0)), ("B", stats(1))], ["nav", "arm"])
    second = m.add([("A2", stats(2)), ("B", stats(3))], ["nav", "arm"])
    third = m.add([("A3", stats(4)), ("B", stats(5))], ["arm", "arm"])
    assert second == first
    assert third[1] == first[1] and third[0] != first[0]


def levels(mean: list[float], n: int = 40, seed: int = 0):
    from sas_pipe.segment.merge import LevelStats

    rng = np.random.default_rng(seed)
    return LevelStats.of(np.asarray(mean) + 0.01 * rng.standard_normal((n, len(mean))))


def test_level_stats_evidence_is_the_constant_only_regression():
    from sas_pipe.segment.evidence import direct_log_evidence
    from sas_pipe.segment.merge import LevelStats

    rng = np.random.default_rng(3)
    Y = 0.2 + 0.01 * rng.standard_normal((25, 2))
    prior = RegressionPrior(1e-4, 1e-4, 1.0, 1e-4)
    want = sum(direct_log_evidence(np.ones((25, 1)), Y[:, c], prior) for c in range(2))
    assert np.isclose(LevelStats.of(Y).log_evidence(prior), want, rtol=1e-10)


def test_merging_on_the_commands_matches_segments_by_their_command_levels():
    # the second demonstration has an extra segment; its other segments carry other
    # abstractions (near-tied spaces) but the same commands: they join by their levels
    m = ChainMerger(RegressionPrior(), match_on="commands",
                    levels_prior=RegressionPrior(1e-4, 1e-4, 1.0, 1e-4))
    a, b, c = [0.3, 0.0], [0.0, 0.5], [0.0, -0.4]
    first = m.add([("A", stats(0)), ("B", stats(1)), ("C", stats(2))], ["arm"] * 3,
                  [levels(a, seed=1), levels(b, seed=2), levels(c, seed=3)])
    second = m.add([("A2", stats(3)), ("B", stats(4)), ("X", stats(5)), ("C2", stats(6))],
                   ["arm"] * 4, [levels(a, seed=4), levels(b, seed=5), levels([0.4, 0.4], seed=6),
                                 levels(c, seed=7)])
    assert [second[0], second[1], second[3]] == first
    assert second[2] not in first
    names = m.names()
    assert [names[i] for i in second] == ["skill-00", "skill-01", "skill-02", "skill-03"]


def test_merging_on_the_commands_needs_the_levels():
    import pytest

    m = ChainMerger(RegressionPrior(), match_on="commands")
    with pytest.raises(ValueError, match="command levels"):
        m.add([("A", stats(0))], ["arm"])


def test_a_command_continuous_across_a_cut_has_a_small_jump_and_a_step_a_large_one():
    from sas_pipe.segment.merge import cut_jumps

    rng = np.random.default_rng(0)
    t = np.arange(60, dtype=np.float64)
    # level 0: a ramp that saturates at step 20 (continuous, its law changes); at step 40 it
    # steps from 0.3 to 0.0 (a new set-point); level 1 is noise throughout
    ramp = np.minimum(0.015 * t, 0.3)
    ramp[40:] = 0.0
    motor = np.column_stack([ramp, np.zeros(60)]) + 0.01 * rng.standard_normal((60, 2))
    z = cut_jumps(motor, [0, 20, 40], [19, 39, 59], noise_sd=0.01)
    assert z[0] == 0.0
    assert z[1] < 3.0
    assert z[2] > 10.0


def test_skills_passed_with_a_continuous_command_in_most_demonstrations_join():
    from sas_pipe.segment.merge import join_continuous

    # skills 0 -> 1 continuous in two of three demonstrations (a regime switch), 1 -> 2 a
    # jump in all; 2 -> 3 continuous in one of two only
    chains = [([0, 1, 2, 3], [0.0, 1.0, 9.0, 1.0]),
              ([0, 1, 2], [0.0, 2.0, 12.0]),
              ([0, 1, 2, 3], [0.0, 7.0, 8.0, 5.0])]
    assert join_continuous(chains, 3.0) == {0: 0, 1: 0, 2: 2, 3: 3}
    assert join_continuous(chains, 0.0) == {0: 0, 1: 1, 2: 2, 3: 3}


def test_the_join_threshold_scaled_by_length():
    from sas_pipe.segment.merge import join_continuous, join_limit

    assert join_limit(90) == pytest.approx(3.0, abs=0.01)
    assert join_limit(300) == pytest.approx(3.38, abs=0.01)
    # jumps of 3.2 between two skills: a jump at 3 fixed; continuous between segments of
    # 150 steps each (limit 3.38), not between segments of 20 (2.45)
    chains = [([0, 1], [0.0, 3.2]), ([0, 1], [0.0, 3.2])]
    assert join_continuous(chains, 3.0) == {0: 0, 1: 1}
    assert join_continuous(chains, 3.0, [[150, 150], [150, 150]]) == {0: 0, 1: 0}
    assert join_continuous(chains, 3.0, [[20, 20], [20, 20]]) == {0: 0, 1: 1}
    assert join_continuous(chains, 0.0, [[150, 150], [150, 150]]) == {0: 0, 1: 1}


def test_an_occasional_skill_takes_the_name_of_its_continuous_neighbour_of_its_program():
    from sas_pipe.segment.merge import join_occasional

    # five demonstrations: 0 (nav) -> 1 (arm) -> 2 (arm) -> 3 (nav); skill 4 (arm) cuts skill 1
    # in two in one of them (a jump of 4 from 1, of 80 into 2): it takes 1's name; skill 5
    # (arm) in one demonstration after 3 (nav) only: no neighbour of its program, it stays
    chains = [([0, 1, 2, 3], [0.0, 50.0, 80.0, 60.0], ["nav", "arm", "arm", "nav"]),
              ([0, 1, 4, 2, 3], [0.0, 50.0, 4.0, 80.0, 60.0],
               ["nav", "arm", "arm", "arm", "nav"]),
              ([0, 1, 2, 3], [0.0, 40.0, 70.0, 50.0], ["nav", "arm", "arm", "nav"]),
              ([0, 1, 2, 3, 5], [0.0, 40.0, 70.0, 50.0, 2.0],
               ["nav", "arm", "arm", "nav", "arm"]),
              ([0, 1, 2, 3], [0.0, 45.0, 75.0, 55.0], ["nav", "arm", "arm", "nav"])]
    rep = join_occasional(chains, 0.5)
    assert rep == {0: 0, 1: 1, 2: 2, 3: 3, 4: 1, 5: 5}
    assert join_occasional(chains, 0.0) == {i: i for i in range(6)}
    # the smaller jump decides between two neighbours of the program: 4 -> 2 when its cut to
    # 2 is the continuous one; an idle skill ("") may take any program's name
    chains[1] = ([0, 1, 4, 2, 3], [0.0, 50.0, 30.0, 1.0, 60.0],
                 ["nav", "arm", "", "arm", "nav"])
    assert join_occasional(chains, 0.5)[4] == 2
    # in two demonstrations (still fewer than half): the neighbour next to it in both visits
    chains[3] = ([0, 1, 2, 4, 3], [0.0, 40.0, 70.0, 9.0, 50.0], ["nav", "arm", "arm", "arm", "nav"])
    chains[1] = ([0, 1, 4, 2, 3], [0.0, 50.0, 4.0, 80.0, 60.0],
                 ["nav", "arm", "arm", "arm", "nav"])
    assert join_occasional(chains, 0.5)[4] == 2     # next to 2 in both: joins 2
    chains[3] = ([0, 4, 1, 2, 3], [0.0, 9.0, 40.0, 70.0, 50.0], ["nav", "arm", "arm", "arm", "nav"])
    assert join_occasional(chains, 0.5)[4] == 1     # next to 1 in both (after, before)
    chains[3] = ([0, 1, 2, 3, 4], [0.0, 40.0, 70.0, 50.0, 9.0], ["nav", "arm", "arm", "nav", "arm"])
    assert join_occasional(chains, 0.5)[4] == 4     # next to 1, then 3 (nav): stays


def test_joined_skills_share_one_name_in_chain_order():
    from sas_pipe.segment.merge import join_continuous

    # two demonstrations; the first skill of each is split in two by a regime switch (a
    # continuous cut) in one of them: both get one name, and the sequence of names per
    # demonstration is the sequence of its controllers
    m = ChainMerger(RegressionPrior(), match_on="commands",
                    levels_prior=RegressionPrior(1e-4, 1e-4, 1.0, 1e-4))
    a1, a2, b, c = [0.3, 0.0], [0.25, 0.05], [0.0, 0.5], [0.0, -0.4]
    one = m.add([("A", stats(0)), ("A", stats(1)), ("B", stats(2)), ("C", stats(3))],
                ["arm"] * 4, [levels(a1, seed=1), levels(a2, seed=2), levels(b, seed=3),
                              levels(c, seed=4)])
    two = m.add([("A", stats(5)), ("A", stats(6)), ("B", stats(7)), ("C", stats(8))],
                ["arm"] * 4, [levels(a1, seed=5), levels(a2, seed=6), levels(b, seed=7),
                              levels(c, seed=8)])
    names = m.names(join_continuous([(one, [0.0, 0.5, 20.0, 30.0]),
                                     (two, [0.0, 1.5, 25.0, 40.0])], 3.0))
    assert [names[i] for i in one] == ["skill-00", "skill-00", "skill-01", "skill-02"]
    assert [names[i] for i in two] == [names[i] for i in one]
    # without joining: each segment its own skill, as before
    assert [m.names()[i] for i in one] == ["skill-00", "skill-01", "skill-02", "skill-03"]


def test_an_idle_segment_may_join_a_skill_of_any_program_a_driving_one_only_its_own():
    m = ChainMerger(RegressionPrior(), match_on="commands",
                    levels_prior=RegressionPrior(1e-4, 1e-4, 1.0, 1e-4))
    first = m.add([("A", stats(0)), ("B", stats(1))], ["arm", "nav"],
                  [levels([0.0, 0.0], seed=1), levels([0.0, 0.5], seed=2)])
    # the first segment is idle ("": nothing drives) and explained by another program's
    # model: it joins; a driving segment of the other program does not
    second = m.add([("C", stats(2)), ("B", stats(3))], ["", "nav"],
                   [levels([0.0, 0.0], seed=3), levels([0.0, 0.5], seed=4)])
    third = m.add([("C", stats(4)), ("B", stats(5))], ["nav", "nav"],
                  [levels([0.0, 0.0], seed=5), levels([0.0, 0.5], seed=6)])
    assert second == first
    assert third[1] == first[1] and third[0] != first[0]


def test_every_chain_is_folded_first_once_or_twenty_evenly_spaced():
    from sas_pipe.segment.merge import fold_starts

    assert fold_starts(3) == [0, 1, 2]
    assert fold_starts(40) == list(range(0, 40, 2))
    assert fold_starts(0) == []


def test_the_consensus_joins_segments_most_folds_put_together():
    from sas_pipe.segment.merge import consensus

    # five segments, three folds: 0 and 1 together in all; 1 and 2 in two of three (joined,
    # and so 0 with 2); 3 and 4 together in one only (apart); the groups numbered by position
    labels = np.array([[7, 7, 7, 5, 5],
                       [1, 1, 1, 2, 3],
                       [4, 4, 9, 8, 6]])
    got = consensus(labels, np.array([0.0, 0.5, 1.0, 0.2, 0.9]))
    assert got.tolist() == [1, 1, 1, 0, 2]   # means 0.5, 0.2, 0.9
    # ties of mean position: the group with the earlier first segment first
    assert consensus(np.array([[0, 1], [0, 1]]), np.array([0.5, 0.5])).tolist() == [0, 1]


def test_the_consensus_is_the_majority_graph_of_every_pair_of_segments():
    from scipy.sparse.csgraph import connected_components

    from sas_pipe.segment.merge import consensus

    rng = np.random.default_rng(0)
    for _ in range(50):
        labels = rng.integers(0, 3, (5, 12))
        together = sum((row[:, None] == row[None, :]).astype(int) for row in labels)
        _, want = connected_components(2 * together > 5, directed=False)
        got = consensus(labels, rng.random(12))
        assert ((want[:, None] == want[None, :]) == (got[:, None] == got[None, :])).all()

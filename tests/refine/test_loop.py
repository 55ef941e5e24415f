"""The curve loop: deterministic for a seed, resumable at any round, stored rounds on disk."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sas_pipe.refine.loop import CurveSpec, RoundStore, run_curves
from sas_pipe.refine.store import FileRoundStore
from sas_pipe.testing.toy_tasks import STARTS, lq_episodes


def _specs(digest: str = "d") -> list[CurveSpec]:
    return [CurveSpec(("lq", sp, st), np.full((2, 1), x0), np.full((2, 1), 0.2), len(STARTS),
                      digest)
            for sp, x0 in (("a", 0.0), ("b", -0.5)) for st in ("fitted", "zero")]


def _thetas(rounds):
    return [np.stack([r.theta for r in rs]) for rs in rounds]


def test_same_seed_same_curves_other_seed_other_curves():
    one = run_curves(_specs(), 4, 3, 3, 7, lq_episodes, RoundStore())
    two = run_curves(_specs(), 4, 3, 3, 7, lq_episodes, RoundStore())
    other = run_curves(_specs(), 4, 3, 3, 8, lq_episodes, RoundStore())
    for a, b in zip(_thetas(one), _thetas(two)):
        np.testing.assert_array_equal(a, b)
    assert any(not np.array_equal(a, c) for a, c in zip(_thetas(one), _thetas(other)))
    # a curve's numbers do not depend on which other curves run beside it
    alone = run_curves(_specs()[2:3], 4, 3, 3, 7, lq_episodes, RoundStore())
    np.testing.assert_array_equal(_thetas(alone)[0], _thetas(one)[2])


class Stop(Exception):
    pass


def test_a_stopped_run_resumes_at_its_first_missing_round(tmp_path):
    calls = {"n": 0, "episodes": 0}

    def stops_in_round_3(requests):
        calls["n"] += 1
        if calls["n"] == 3:
            raise Stop
        calls["episodes"] += len(requests)
        return lq_episodes(requests)

    store = FileRoundStore(tmp_path)
    with pytest.raises(Stop):
        run_curves(_specs(), 4, 3, 3, 7, stops_in_round_3, store)
    stored = sorted(p.name for p in (tmp_path / "parts").rglob("round_*.npz"))
    assert stored == sorted(["round_0000.npz", "round_0001.npz"] * 4)
    ran_before = calls["episodes"]
    calls["n"] = 10
    resumed = run_curves(_specs(), 4, 3, 3, 7, stops_in_round_3, FileRoundStore(tmp_path))
    # rounds 2, 3 (explored) and 4 (evaluation only) ran again, 0 and 1 were read back
    per_round = len(STARTS) * (1 + 3)
    assert calls["episodes"] - ran_before == 4 * (2 * per_round + len(STARTS))
    unbroken = run_curves(_specs(), 4, 3, 3, 7, lq_episodes, RoundStore())
    for a, b in zip(_thetas(resumed), _thetas(unbroken)):
        np.testing.assert_array_equal(a, b)
    for ra, rb in zip(resumed[1], unbroken[1]):
        np.testing.assert_array_equal(ra.eval_return, rb.eval_return)
        np.testing.assert_array_equal(ra.weights, rb.weights)
        assert ra.eval_weight == rb.eval_weight


def test_stale_rounds_are_run_again_and_a_bigger_budget_adds_batches(tmp_path):
    count = {"n": 0}

    def counting(requests):
        count["n"] += len(requests)
        return lq_episodes(requests)

    run_curves(_specs("old"), 2, 3, 3, 7, counting, FileRoundStore(tmp_path))
    first = count["n"]
    run_curves(_specs("old"), 2, 3, 3, 7, counting, FileRoundStore(tmp_path))
    assert count["n"] == first                      # all stored: nothing ran
    run_curves(_specs("new"), 2, 3, 3, 7, counting, FileRoundStore(tmp_path))
    assert count["n"] == 2 * first                  # another digest: all ran again
    count["n"] = 0
    more = run_curves(_specs("new"), 3, 3, 3, 7, counting, FileRoundStore(tmp_path))
    # rounds 0, 1 reused; round 2 (stored as the last, unexplored one) and 3 ran
    assert count["n"] == 4 * (len(STARTS) * 4 + len(STARTS))
    assert [r.index for r in more[0]] == [0, 1, 2, 3]


def test_file_store_round_trip_and_a_damaged_file_is_not_a_round(tmp_path):
    rounds = run_curves(_specs(), 1, 2, 2, 0, lq_episodes, FileRoundStore(tmp_path))
    store = FileRoundStore(tmp_path)
    spec = _specs()[1]
    back = store.load(spec, 0)
    for f in dataclasses.fields(back):
        np.testing.assert_array_equal(getattr(back, f.name), getattr(rounds[1][0], f.name))
    assert store.load(dataclasses.replace(spec, digest="other"), 0) is None
    store.path(spec, 1).write_bytes(b"not a round")
    assert store.load(spec, 1) is None

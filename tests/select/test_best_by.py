"""`best_by`: the best space the equivalent set is tested against, by summed held-out error
(rank 1, the default) or by fold majority (Copeland), on small exact fold-error tables: a
space catastrophic on one fold, Copeland ties, cycles, resampled folds, and the default's
selection unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sas_pipe.engine import EngineConfig
from sas_pipe.errors import ConfigError
from sas_pipe.model.bootstrap import draws as fold_draws
from sas_pipe.model.config import SelectConfig
from sas_pipe.select.decide import decide_segment, fold_majority
from sas_pipe.select.stage import select
from sas_pipe.testing.synthetic import SyntheticSpec, write_run

ENG = EngineConfig(progress=False)
ALL = np.array([True, True, True, True])


def _rows(n_state, folds):
    return [{"segment": "s", "abstraction": f"S{i}", "eligible": True, "e_value": float(f.sum()),
             "bic": float(f.sum()), "heldout": float(f.sum()), "rss_value": 1.0, "n_state": n,
             "flags": [], "edf_value": 10.0, "win_rate_heldout": math.nan}
            for i, (n, f) in enumerate(zip(n_state, folds))]


def test_a_space_catastrophic_on_one_fold_is_still_the_majoritys_best():
    # S1 is lower than S0 and S2 on 9 of 10 folds, 1e4 on the tenth: the sum prefers S0
    folds = [np.full(10, 2.0), np.r_[np.ones(9), 1e4], np.full(10, 3.0)]
    assert fold_majority(folds, np.array([True] * 3)).tolist() == [1]
    # S0 beats S2 on all folds, S1 beats both on 9: Copeland +2, 0, -2
    assert int(np.argmin([f.sum() for f in folds])) == 0


def test_copeland_ties_go_to_the_least_sum_then_library_order():
    # a cycle: S0 < S1 on 2 of 3 folds, S1 < S2 on 2 of 3, S2 < S0 on 2 of 3; every score 0
    folds = [np.array([1.0, 2.0, 3.0]), np.array([2.0, 3.0, 1.0]),
             np.array([3.0, 1.0, 1.9])]
    assert fold_majority(folds, np.array([True] * 3)).tolist() == [2]      # sum 5.9
    folds[2] = np.array([3.0, 1.0, 2.0])                                   # sums 6, 6, 6
    assert fold_majority(folds, np.array([True] * 3)).tolist() == [0]
    # a pair lower on as many folds as the other (equal errors vote for neither) is a draw
    folds = [np.array([1.0, 2.0, 5.0]), np.array([2.0, 1.0, 5.0])]
    assert fold_majority(folds, np.array([True, True])).tolist() == [0]     # sums 8, 8


def test_ineligible_unfitted_and_unscored_spaces():
    folds = [np.full(4, 2.0), np.ones(4), None, np.array([0.5, 0.5, 0.5, np.nan])]
    # S1 (ineligible) and S2 (no folds) take no part; S3's unscored fold is above every
    # finite error, yet it is lower than S0 on 3 of 4 folds
    assert fold_majority(folds, np.array([True, False, True, True])).tolist() == [3]
    assert fold_majority([None, None], np.array([True, True])).tolist() == [-1]
    assert fold_majority(folds, np.array([False] * 4), fold_draws(4, 3, 0)).tolist() == [-1] * 3


def test_resampled_folds_vote_as_often_as_they_are_drawn():
    rng = np.random.default_rng(7)
    folds = [rng.lognormal(0.0, 1.0, 6) for _ in range(4)]
    mult = fold_draws(6, 50, 3)
    got = fold_majority(folds, ALL, mult)
    for d in range(len(mult)):
        rep = np.repeat(np.arange(6), mult[d].astype(int))
        assert got[d] == fold_majority([f[rep] for f in folds], ALL)[0]


def test_majority_tests_the_set_against_its_best_and_p_best_follows_it():
    K = 10
    folds = [np.full(K, 2.0),                                  # sum 20: rank 3
             np.r_[np.ones(9), 100.0],                         # lower than each on 8-9
             np.r_[np.full(8, 1.5), np.full(2, 0.5)],          # worse than S1 on 8 of 10
             np.full(K, 1.2)]                                   # sum 12: rank 1
    mult = fold_draws(K, 200, 0)
    draws = [mult @ f for f in folds]
    got = {}
    for best_by in ("sum", "majority"):
        rows = _rows([6, 5, 3, 2], folds)
        got[best_by] = decide_segment(rows, SelectConfig(best_by=best_by), "heldout", draws, K,
                                      folds)
        got[best_by + "_rows"] = rows
    s, m = got["sum_rows"], got["majority_rows"]
    assert [r["rank"] for r in s] == [r["rank"] for r in m] == [3, 4, 2, 1]
    # sum: S3 is the best (sum 12); everything is tested against it
    assert [r["folds_worse"] for r in s] == [10, 1, 8, 0]
    # majority: S1 (Copeland +3) is the best, though rank 4; S0 is worse than it on 9 of 10
    # (out), S2 on 8 (in, not core), S3 on 9 (out) ...
    assert [r["folds_worse"] for r in m] == [9, 0, 8, 9]
    assert [r["folds_compared"] for r in m] == [10, 0, 10, 10]
    assert m[1]["p_not_worse"] == 1.0 and m[0]["p_not_worse"] == 11 / 1024
    # ... and p_best is the share of the same draws in which each space is the majority best
    won = fold_majority(folds, ALL, mult)
    assert [r["p_best"] for r in m] == [float(np.mean(won == i)) for i in range(4)]
    assert sum(r["p_best"] for r in m) == pytest.approx(1.0)
    assert [r["equivalent"] for r in m] == [r["p_best"] >= 0.05 or i in (1, 2)
                                            for i, r in enumerate(m)]
    # the core of the majority's set is S1 alone (S2 worse on 8 of 10): chosen S1
    assert got["majority"] == "S1" and m[1]["selected"]
    # the sum's p_best: first in the summed draws
    assert s[3]["p_best"] == float(np.mean(np.argmin(np.stack(draws), 0) == 3))


def test_without_fold_errors_or_a_bootstrap_majority_falls_back_or_still_decides():
    K = 6
    folds = [np.full(K, 2.0), np.r_[np.ones(5), 100.0]]
    # no fold errors (the paper's criterion, BIC): rank 1 is the best, as with sum
    rows = _rows([4, 4], folds)
    assert decide_segment(rows, SelectConfig(best_by="majority"), "heldout", None, K,
                          None) == "S0"
    # no bootstrap: the majority's best, no p_best
    rows = _rows([4, 4], folds)
    assert decide_segment(rows, SelectConfig(best_by="majority", bootstrap_draws=0), "heldout",
                          None, K, folds) == "S1"
    assert math.isnan(rows[1]["p_best"]) and rows[0]["folds_worse"] == 5


def test_a_bad_best_by_is_rejected_in_one_line():
    with pytest.raises(ConfigError) as e:
        SelectConfig(best_by="median")
    assert "\n" not in str(e.value) and "majority" in str(e.value)


def test_the_default_is_the_sum_and_majority_changes_the_decision_columns_only(tmp_path):
    lib = write_run(tmp_path / "run", SyntheticSpec(), 10, seed=3)
    base = {"abstractions": lib, "trends": False, "bootstrap_draws": 50}
    default = select(tmp_path / "run", SelectConfig(**base), ENG).selection
    summed = select(tmp_path / "run", SelectConfig(**base, best_by="sum"), ENG).selection
    assert default.equals(summed)
    major = select(tmp_path / "run", SelectConfig(**base, best_by="majority"), ENG).selection
    decided = {"equivalent", "selected", "near_tie", "verdict", "p_best", "p_not_worse",
               "folds_worse", "folds_compared", "excess_lo", "excess_median", "excess_hi",
               "flags"}
    same = [c for c in default.columns if c not in decided]
    assert major.select(same).equals(default.select(same))
    for seg in major["segment"].unique():
        rows = major.filter(major["segment"] == seg)
        assert rows["selected"].sum() == 1
        # the best the set was tested against: compared on no fold, always in
        best = rows.filter(rows["folds_compared"] == 0)
        assert best.height >= 1 and best["equivalent"].all()


def test_the_summary_says_which_best_the_set_was_tested_against():
    from sas_pipe.report.summary import rule_text

    default = rule_text("heldout", 200, 0.05, "folds", "sign", "core")
    assert rule_text("heldout", 200, 0.05, "folds", "sign", "core", "sum") == default
    assert "fold majority" not in default and "best score is always in" in default
    major = rule_text("heldout", 200, 0.05, "folds", "sign", "core", "majority")
    assert "fold majority" in major and "best score is always in" not in major
    assert "The best space is always in." in major


def test_majority_core_keeps_the_sums_set_and_chooses_around_the_majoritys_best():
    K = 10
    folds = [np.full(K, 2.0),                                  # sum 20
             np.r_[np.ones(9), 100.0],                         # the majority's best (+3)
             np.r_[np.full(8, 1.5), np.full(2, 0.5)],          # sum 13
             np.full(K, 1.2),                                   # the least sum, 12
             np.r_[np.full(4, 0.9), np.full(5, 1.5), 1.25]]    # a draw with S1 (5-5)
    mult = fold_draws(K, 200, 0)
    draws = [mult @ f for f in folds]
    assert fold_majority(folds, np.ones(5, bool)).tolist() == [1]
    picks, sets = {}, {}
    for best_by in ("sum", "majority_core"):
        rows = _rows([6, 5, 3, 2, 4], folds)
        picks[best_by] = decide_segment(rows, SelectConfig(best_by=best_by), "heldout", draws,
                                        K, folds)
        sets[best_by] = rows
    s, m = sets["sum"], sets["majority_core"]
    # the set, its counts and p_best are the sum's, column for column
    for col in ("equivalent", "folds_worse", "folds_compared", "p_not_worse", "p_best"):
        assert [r[col] for r in s] == [r[col] for r in m]
    assert [r["folds_worse"] for r in s] == [10, 1, 8, 0, 6]
    assert [r["equivalent"] for r in s] == [False, True, True, True, True]
    # sum: the core around S3 (S1 worse on 1 of 10; S2 on 8, S4 on 6: edge): S3 (2 variables)
    assert picks["sum"] == "S3"
    # majority_core: around S1 (S3 worse than it on 9, S2 on 8, S4 on 5 of 10): S1, S4
    assert picks["majority_core"] == "S4" and m[4]["selected"] and m[1]["near_tie"]
    # choose_from set ignores the core, whichever best it is around
    rows = _rows([6, 5, 3, 2, 4], folds)
    assert decide_segment(rows, SelectConfig(best_by="majority_core", choose_from="set"),
                          "heldout", draws, K, folds) == "S3"
    # the core of one: the majority's best S2 (lower than S1 on 9 of 10) over the sum's S1
    folds2 = [np.full(K, 2.0), np.full(K, 1.0), np.r_[np.full(9, 0.9), 50.0]]
    rows = _rows([2, 4, 3], folds2)
    assert decide_segment(rows, SelectConfig(best_by="majority_core"), "heldout",
                          [mult @ f for f in folds2], K, folds2) == "S2"
    assert rows[1]["rank"] == 1 and rows[1]["equivalent"] and rows[2]["folds_worse"] == 1


def test_the_summary_names_the_core_around_the_majoritys_best():
    from sas_pipe.report.summary import rule_text

    text = rule_text("heldout", 200, 0.05, "folds", "sign", "core", "majority_core")
    assert "around the fold majority's best" in text and "best score is always in" in text


def test_majority_core_changes_the_choice_columns_only(tmp_path):
    lib = write_run(tmp_path / "run", SyntheticSpec(), 10, seed=3)
    base = {"abstractions": lib, "trends": False, "bootstrap_draws": 50}
    default = select(tmp_path / "run", SelectConfig(**base), ENG).selection
    core = select(tmp_path / "run", SelectConfig(**base, best_by="majority_core"),
                  ENG).selection
    same = [c for c in default.columns if c not in {"selected", "near_tie", "flags"}]
    assert core.select(same).equals(default.select(same))
    assert (core["selected"] <= core["equivalent"]).all()
    for seg in core["segment"].unique():
        assert core.filter(core["segment"] == seg)["selected"].sum() == 1


def test_the_printed_line_names_the_cores_centre():
    import polars as pl

    from sas_pipe.select.choices import choice_lines

    K = 10
    folds = [np.full(K, 2.0), np.r_[np.ones(9), 100.0], np.r_[np.full(8, 1.5), np.full(2, 0.5)],
             np.full(K, 1.2), np.r_[np.full(4, 0.9), np.full(5, 1.5), 1.25]]
    mult = fold_draws(K, 200, 0)
    rows = _rows([6, 5, 3, 2, 4], folds)
    decide_segment(rows, SelectConfig(best_by="majority_core"), "heldout",
                   [mult @ f for f in folds], K, folds)
    table = pl.DataFrame([{k: r[k] for k in ("segment", "abstraction", "eligible", "selected",
                                              "equivalent", "verdict", "p_best", "score",
                                              "n_state", "edf_value")}
                          | {"n_samples": 100, "n_basis": 10} for r in rows])
    line = choice_lines(table, "heldout", "majority_core")[0]
    assert line.startswith("s: S4 ") and "worse than the fold majority's best" in line
    assert "worse than the best on" in choice_lines(table)[0]

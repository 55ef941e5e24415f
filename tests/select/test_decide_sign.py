"""The sign test of the equivalent set on exact numbers: the binomial tail, the counts per fold
(ties set aside, an unscored fold lost), the set it gives with the bootstrap's p_best, and on a
small run the columns it writes and leaves alone."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import polars as pl
import pytest

from sas_pipe.engine import EngineConfig
from sas_pipe.errors import ConfigError
from sas_pipe.model.config import SelectConfig
from sas_pipe.select.decide import binomial_tail, decide_segment, sign_test, signed_rank_tail
from sas_pipe.select.stage import select
from sas_pipe.testing.synthetic import SyntheticSpec, write_run

ENG = EngineConfig(progress=False)


def test_binomial_tail_is_exact():
    assert binomial_tail(0, 0) == 1.0 and binomial_tail(-1, 5) == 1.0
    assert binomial_tail(6, 5) == 0.0
    assert binomial_tail(5, 5) == 1 / 32
    # at 20 folds: worse on 15 is out at 0.05, on 14 is not
    assert binomial_tail(15, 20) == float(Fraction(21700, 2 ** 20))
    assert binomial_tail(14, 20) == float(Fraction(21700 + 38760, 2 ** 20))
    assert binomial_tail(15, 20) < 0.05 < binomial_tail(14, 20)


def test_sign_test_counts_worse_folds_sets_ties_aside_and_loses_unscored_ones():
    best = np.array([1.0, 1.0, 1.0, 1.0, 1.0])
    folds = [best,
             np.array([1.01, 1.01, 1.01, 1.01, 1.01]),     # a little worse on every fold
             np.array([2.0, 0.5, 2.0, 0.5, 1.0]),          # 2 worse, 2 better, 1 tie
             np.array([1e9, 0.5, 0.5, 0.5, 0.5]),          # catastrophic on one fold
             np.array([np.nan, 0.5, 0.5, 0.5, 0.5]),       # unscored on one: lost
             None,                                         # not fitted
             np.array([0.5] * 5)]                          # ineligible
    t = sign_test(folds, np.array([True] * 6 + [False]), 0)
    assert t.worse.tolist() == [0, 5, 2, 1, 1, -1, -1]
    assert t.compared.tolist() == [0, 5, 4, 5, 5, -1, -1]
    assert t.p[:5].tolist() == [1.0, 1 / 32, 11 / 16, 31 / 32, 31 / 32]
    assert math.isnan(t.p[5]) and math.isnan(t.p[6])
    # a fold the best has no finite error on is left out of every comparison
    t = sign_test([np.array([np.inf, 1.0, 1.0]), np.array([5.0, 2.0, 2.0])],
                  np.array([True, True]), 0)
    assert t.worse.tolist() == [0, 2] and t.compared.tolist() == [0, 2]
    with pytest.raises(ValueError, match="fold errors"):
        sign_test([np.ones(3), np.ones(4)], np.array([True, True]), 0)


def test_signed_rank_is_wilcoxons_exact_test_on_the_log_ratios():
    scipy_stats = pytest.importorskip("scipy.stats")
    # ranks 1..4 doubled; W+ >= 7 in 5 of the 16 sign patterns (3+4, 1+2+4, 1+3+4, 2+3+4, all)
    assert signed_rank_tail(np.array([2, 4, 6, 8]), 14) == 5 / 16
    assert signed_rank_tail(np.array([2, 4]), 0) == 1.0
    assert signed_rank_tail(np.array([2, 4]), 7) == 0.0
    rng = np.random.default_rng(4)
    best = rng.lognormal(5.0, 1.0, 12)
    for shift in (-0.3, 0.0, 0.2, 0.6):
        other = best * np.exp(shift + rng.normal(0.0, 0.4, 12))
        t = sign_test([best, other], np.array([True, True]), 0, ranked=True)
        want = scipy_stats.wilcoxon(np.log(other) - np.log(best), alternative="greater",
                                    method="exact").pvalue
        assert t.p[1] == pytest.approx(want, rel=1e-12)
    # a catastrophic fold counts as the largest rank, no more: better on the other 9 by a
    # little, 1e6 times worse on one: W+ = 10 of 55, in; a little worse on the 9: out
    base = np.ones(10)
    better = np.r_[1e6, np.full(9, 0.9)]
    worse = np.r_[1e6, np.full(9, 1.1)]
    t = sign_test([base, better, worse], np.array([True] * 3), 0, ranked=True)
    assert t.p[1] > 0.5 and t.p[2] == 2.0 ** -10
    # ties in the ratios share their mean rank; equal errors are set aside
    t = sign_test([base, np.r_[1.0, 2.0, 2.0, 0.5, 0.5, np.full(5, 1.0)]],
                  np.array([True, True]), 0, ranked=True)
    assert t.compared[1] == 4 and t.worse[1] == 2 and t.p[1] == pytest.approx(11 / 16)


def _rows(n_state, scores):
    return [{"segment": "s", "abstraction": f"S{i}", "eligible": True, "e_value": s,
             "bic": s, "heldout": s, "rss_value": 1.0, "n_state": n, "flags": [],
             "edf_value": 10.0, "win_rate_heldout": math.nan}
            for i, (n, s) in enumerate(zip(n_state, scores))]


def test_the_sign_test_decides_the_set_and_p_best_over_alpha_stays_in():
    K = 10
    best = np.ones(K)
    folds = [best,
             np.full(K, 1.01),                                  # worse on 10 of 10: out
             np.r_[np.full(9, 0.5), 1e4],                       # catastrophic once: in
             np.r_[np.full(8, 1.2), np.full(2, 0.9)],           # worse on 8 of 10: in
             np.r_[np.full(9, 1.2), 0.9]]                       # worse on 9 of 10 ...
    rows = _rows([6, 2, 5, 4, 3], [float(f.sum()) for f in folds[:2]] + [1e4, 11.0, 11.0])
    # ... but first in 10% of the bootstrap's draws: in (p_best >= alpha)
    n = 200
    draws = [np.ones(n), np.full(n, 2.0), np.full(n, 3.0), np.full(n, 3.0), np.full(n, 3.0)]
    draws[4][:20] = 0.5
    pick = decide_segment(rows, SelectConfig(equivalence_test="sign", choose_from="set"),
                          "heldout", draws, K, folds)
    assert [r["equivalent"] for r in rows] == [True, False, True, True, True]
    assert [r["folds_worse"] for r in rows] == [0, 10, 1, 8, 9]
    assert [r["folds_compared"] for r in rows] == [0, 10, 10, 10, 10]
    assert rows[1]["p_not_worse"] == 2.0 ** -10 and rows[4]["p_best"] == 0.1
    assert rows[4]["p_not_worse"] < 0.05
    # the most compact of the set: S4 (3 state variables); S1 (2) is out
    assert pick == "S4" and rows[0]["verdict"] == "undecided"       # 4 of 5 eligible
    # the same rows under the bootstrap test: the fold errors are not read
    rows_b = _rows([6, 2, 5, 4, 3], [r["heldout"] for r in rows])
    decide_segment(rows_b, SelectConfig(equivalence_test="bootstrap"), "heldout", draws, K,
                   folds)
    assert [r["equivalent"] for r in rows_b] == [True, False, False, False, True]
    assert {r["folds_worse"] for r in rows_b} == {None}


def test_without_a_bootstrap_the_sign_test_still_decides():
    folds = [np.ones(6), np.full(6, 2.0), np.r_[np.full(5, 2.0), 0.5]]
    rows = _rows([4, 2, 3], [6.0, 12.0, 10.5])
    pick = decide_segment(rows, SelectConfig(bootstrap_draws=0, equivalence_test="sign",
                                             choose_from="set"), "heldout", None, 6, folds)
    # worse on 6 of 6 (p 1/64): out; on 5 of 6 (p 7/64): in
    assert [r["equivalent"] for r in rows] == [True, False, True]
    assert pick == "S2" and math.isnan(rows[0]["p_best"])


def test_a_bad_equivalence_test_is_rejected_in_one_line():
    with pytest.raises(ConfigError) as e:
        SelectConfig(equivalence_test="ttest")
    assert "\n" not in str(e.value) and "sign" in str(e.value)


@pytest.mark.parametrize("test", ["signed_rank", "sign"])
def test_the_fold_tests_change_the_set_columns_only(tmp_path, test):
    lib = write_run(tmp_path / "run", SyntheticSpec(), 10, seed=3)
    sign = select(tmp_path / "run", SelectConfig(abstractions=lib, trends=False,
                                                 bootstrap_draws=50, equivalence_test=test),
                  ENG).selection
    boot = select(tmp_path / "run", SelectConfig(abstractions=lib, trends=False,
                                                 bootstrap_draws=50,
                                                 equivalence_test="bootstrap"), ENG).selection
    decided = {"equivalent", "selected", "near_tie", "verdict", "p_not_worse", "folds_worse",
               "folds_compared", "flags"}
    same = [c for c in sign.columns if c not in decided]
    assert sign.select(same).equals(boot.select(same))
    assert boot["folds_worse"].is_null().all()
    el = sign.filter(pl.col("eligible"))
    assert el["folds_compared"].is_not_null().all()
    # in the set: the best, not found worse, or first in at least 5% of the draws
    want = (el["rank"] == 1) | (el["p_not_worse"] >= 0.05) | (el["p_best"] >= 0.05)
    assert el["equivalent"].to_list() == want.to_list()
    for seg in el["segment"].unique():
        assert el.filter((pl.col("segment") == seg) & pl.col("selected")).height == 1


def test_a_rung_without_refits_keeps_the_fold_draws_and_the_fit(tmp_path):
    """The learning curve's rungs skip the bootstrap's refits (FitGroup.refit False): the
    held-out folds' draws, the row and the weights are those of the rung with them."""
    from sas_pipe.artifacts.features import feature_tables
    from sas_pipe.fitting.mapreduce import FOLD_DRAWS, FitGroup, fit_group_task, fit_item
    from sas_pipe.model.bootstrap import draws
    from sas_pipe.select.stage import build_plan, reduce_demos
    from sas_pipe.testing.synthetic import PADDED_SEGMENTS, write_padded_run

    lib = write_padded_run(tmp_path / "run", 6, 8)
    cfg = SelectConfig(abstractions=lib, n_rbf=60, trends=False, heldout_folds=6)
    paths = feature_tables(tmp_path / "run")
    plan = build_plan(paths, cfg)
    red = reduce_demos(paths, plan, cfg, ENG)
    a = plan.abstractions[0]
    key = (PADDED_SEGMENTS[0], a.name)
    folds = tuple(f.get(key, a.zero_stats()) for f in red.folds)
    present = tuple(key in f for f in red.folds)
    rungs = ((3, draws(3, 10, 0)), (6, draws(6, 10, 0)))
    item = fit_item(folds, present, cfg, None)
    full = fit_group_task(FitGroup(item, rungs))
    lean = fit_group_task(FitGroup(item, rungs, (False, True)))
    assert set(lean[0].draws) == {FOLD_DRAWS} and set(lean[1].draws) == set(full[1].draws)
    for got, want in zip(lean, full):
        assert np.array_equal(got.draws[FOLD_DRAWS], want.draws[FOLD_DRAWS])
        assert np.array_equal(got.w, want.w) and np.array_equal(got.fold_errors,
                                                                want.fold_errors)
        assert got.row.keys() == want.row.keys()
        assert all(got.row[c] == want.row[c] or got.row[c] != got.row[c] for c in got.row)


def test_the_summary_states_the_test_that_decided():
    from sas_pipe.report.summary import rule_text

    sign = rule_text("heldout", 200, 0.05, "folds", "sign")
    assert "exact sign test" in sign and "`p_best`) is in regardless" in sign
    assert "signed-rank" in rule_text("heldout", 200, 0.05, "folds", "signed_rank")
    # a selection made before the option: the bootstrap's words
    old = rule_text("heldout", 200, 0.05, "folds", None)
    assert "drawn again with replacement" in old and "sign test" not in old
    # the chosen space's pool: the set, or its core
    assert "member of the set:" in sign and "set's core" not in sign
    core = rule_text("heldout", 200, 0.05, "folds", "sign", "core")
    assert "member of the set's core" in core
    assert "set's core" not in rule_text("heldout", 200, 0.05, "folds", "bootstrap", "core")


def test_choose_from_core_skips_the_sets_edge():
    """The core around the least summed error (--best-by sum); the default's core is around
    the fold majority's best (below, and tests/select/test_best_by.py)."""
    K = 10
    folds = [np.ones(K),
             np.full(K, 1.01),                                  # worse on 10 of 10: out
             np.r_[np.full(9, 0.5), 1e4],                       # worse on 1 of 10: core
             np.r_[np.full(8, 1.2), np.full(2, 0.9)],           # worse on 8 of 10: edge
             np.r_[np.full(5, 1.2), np.full(5, 0.9)]]           # worse on 5 of 10: core
    rows = _rows([6, 2, 5, 4, 3], [10.0, 10.1, 1e4, 11.0, 10.5])
    draws = [np.ones(200), *(np.full(200, 2.0) for _ in range(4))]
    picks = {}
    for rule in ("set", "core"):
        rows = _rows([6, 2, 5, 4, 3], [10.0, 10.1, 1e4, 11.0, 10.5])
        picks[rule] = decide_segment(rows, SelectConfig(choose_from=rule, best_by="sum"),
                                     "heldout", draws, K, folds)
        assert [r["equivalent"] for r in rows] == [True, False, True, True, True]
    # the set's most compact member (S4, 3 variables, worse on 5 of 10) is in the core too
    assert picks == {"set": "S4", "core": "S4"}
    # the default: the core around S2, lowest on 9 of the 10 folds (its tenth catastrophic),
    # which S4 is worse than on 9 of 10: S2 is chosen, from the same set
    rows = _rows([6, 2, 5, 4, 3], [10.0, 10.1, 1e4, 11.0, 10.5])
    assert decide_segment(rows, SelectConfig(), "heldout", draws, K, folds) == "S2"
    assert [r["equivalent"] for r in rows] == [True, False, True, True, True]
    folds[4] = np.r_[np.full(7, 1.2), np.full(3, 0.9)]          # worse on 7 of 10: edge now
    for rule, want in (("set", "S4"), ("core", "S2")):
        rows = _rows([6, 2, 5, 4, 3], [10.0, 10.1, 1e4, 11.0, 10.5])
        assert decide_segment(rows, SelectConfig(choose_from=rule, best_by="sum"), "heldout",
                              draws, K, folds) == want
        assert rows[4]["equivalent"] and rows[3]["equivalent"]   # the set itself unchanged
    # the bootstrap test counts no folds: the core is the whole set
    rows = _rows([6, 2, 5, 4, 3], [10.0, 10.1, 1e4, 11.0, 10.5])
    draws[4][:20] = 0.5
    assert decide_segment(rows, SelectConfig(choose_from="core", equivalence_test="bootstrap"),
                          "heldout", draws, K, folds) == "S4"


def test_a_bad_choose_from_is_rejected_in_one_line():
    with pytest.raises(ConfigError) as e:
        SelectConfig(choose_from="edge")
    assert "\n" not in str(e.value) and "core" in str(e.value)


def test_the_printed_line_says_when_the_core_passed_a_smaller_member_over():
    import polars as pl

    from sas_pipe.select.choices import choice_lines

    K = 10
    folds = [np.ones(K), np.full(K, 1.01), np.r_[np.full(9, 0.5), 1e4],
             np.r_[np.full(8, 1.2), np.full(2, 0.9)], np.r_[np.full(7, 1.2), np.full(3, 0.9)]]
    draws = [np.ones(200), *(np.full(200, 2.0) for _ in range(4))]
    lines = {}
    for rule in ("set", "core"):
        rows = _rows([6, 2, 5, 4, 3], [10.0, 10.1, 1e4, 11.0, 10.5])
        decide_segment(rows, SelectConfig(choose_from=rule), "heldout", draws, K, folds)
        table = pl.DataFrame([{k: r[k] for k in ("segment", "abstraction", "eligible",
                                                  "selected", "equivalent", "verdict", "p_best",
                                                  "score", "n_state", "edf_value")}
                              | {"n_samples": 100, "n_basis": 10} for r in rows])
        lines[rule] = choice_lines(table)[0]
    assert lines["set"].startswith("s: S4 ") and "this one the most compact;" in lines["set"]
    assert lines["core"].startswith("s: S2 ")
    assert "worse than the best on at most half of the folds" in lines["core"]

"""The decision on exact numbers: the paired comparison with the best space, the equivalent
set, the most compact member, the verdict, the learning curve's extrapolation."""

from __future__ import annotations

import json
import math

import numpy as np
import polars as pl
import pytest

from sas_pipe.engine import EngineConfig
from sas_pipe.model.bootstrap import compare_to_best, win_rates
from sas_pipe.model.config import SelectConfig
from sas_pipe.select.curve import curve_rungs, more_demos
from sas_pipe.select.decide import decide_segment
from sas_pipe.select.stage import select
from sas_pipe.testing.synthetic import SyntheticSpec, write_run

ENG = EngineConfig(progress=False)


def test_compare_to_best_counts_draws_at_most_the_best_and_the_excess_quantiles():
    best = np.array([10.0, 10.0, 10.0, 10.0])
    other = np.array([9.0, 12.0, 15.0, np.inf])     # better in 1 of 4 draws; unscored in one
    c = compare_to_best([best, other, None], np.array([True, True, False]), 0)
    np.testing.assert_array_equal(c.p_not_worse[:2], [1.0, 0.25])
    assert math.isnan(c.p_not_worse[2])
    # relative excess -0.1, 0.2, 0.5, inf: the inverted-CDF quantiles, no interpolation
    np.testing.assert_array_equal(c.excess[1], [-0.1, 0.2, np.inf])
    np.testing.assert_array_equal(c.excess[0], [0.0, 0.0, 0.0])


def _rows(n_state, scores, edf=None):
    return [{"segment": "s", "abstraction": f"S{i}", "eligible": True, "e_value": s,
             "bic": s, "heldout": s, "rss_value": 1.0, "n_state": n, "flags": [],
             "edf_value": (edf or [10.0] * len(scores))[i]}
            for i, (n, s) in enumerate(zip(n_state, scores))]


def _draws(n, p_le):
    """Draw scores: S0 at 1, the others at 0.9 in the first round(p_le * n) draws, else 2."""
    out = [np.ones(n)]
    for p in p_le:
        d = np.full(n, 2.0)
        d[: round(p * n)] = 0.9
        out.append(d)
    return out


def _decide(rows, draws, n_folds=10, **cfg):
    scores = [{"heldout": d, "paper": d, "bic": d} for d in draws]
    rates = win_rates(scores, np.array([r["eligible"] for r in rows]))
    for r, rate in zip(rows, rates["heldout"]):
        r["win_rate_heldout"] = float(rate)
    return decide_segment(rows, SelectConfig(**cfg), "heldout", draws, n_folds)


def test_the_set_holds_spaces_at_most_the_best_in_5_percent_and_selects_the_most_compact():
    rows = _rows([6, 4, 2, 3], [1.0, 1.5, 3.0, 2.0])
    pick = _decide(rows, _draws(200, [0.10, 0.04, 0.05]))
    assert [r["equivalent"] for r in rows] == [True, True, False, True]
    assert [r["p_not_worse"] for r in rows] == [1.0, 0.10, 0.04, 0.05]
    # the fewest state variables within the set: S3 (3), not S2 (2, outside the set)
    assert pick == "S3" and [r["selected"] for r in rows] == [False, False, False, True]
    assert [r["near_tie"] for r in rows] == [True, True, False, False]
    assert {r["verdict"] for r in rows} == {"undecided"}      # 3 of 4 eligible: most
    assert rows[0]["rank"] == 1 and rows[3]["rank"] == 3     # the ranking is unchanged


def test_every_space_with_p_best_over_alpha_is_in_the_set():
    rng = np.random.default_rng(0)
    for _ in range(50):
        draws = [rng.normal(1.0, 0.3, 200) for _ in range(6)]
        rows = _rows([2] * 6, [float(d.mean()) for d in draws])
        _decide(rows, draws)
        for r in rows:
            if r["p_best"] >= 0.05:
                assert r["equivalent"], r


def test_verdicts_clear_equivalent_and_too_few_folds():
    rows = _rows([4, 4, 4], [1.0, 2.0, 3.0])
    assert _decide(rows, _draws(100, [0.0, 0.01])) == "S0"
    assert rows[0]["verdict"] == "clear" and rows[0]["near_tie"] is False
    rows = _rows([4, 4, 4, 4], [1.0, 2.0, 3.0, 4.0], edf=[30.0, 20.0, 10.0, 5.0])
    # a tie on state variables goes to the fewest effective degrees of freedom
    assert _decide(rows, _draws(100, [0.2, 0.0, 0.0])) == "S1"
    assert rows[0]["verdict"] == "equivalent"                # 2 of 4 eligible
    rows = _rows([4, 4, 4], [1.0, 2.0, 3.0])
    _decide(rows, _draws(100, [0.0, 0.0]), n_folds=4)
    assert rows[0]["verdict"] == "undecided"


def test_without_a_bootstrap_the_set_is_the_margin_near_ties():
    rows = _rows([4, 2, 2], [100.0, 100.05, 150.0])
    pick = decide_segment(rows, SelectConfig(bootstrap_draws=0), "heldout", None, 10)
    assert [r["equivalent"] for r in rows] == [True, True, False]   # within 1e-3 of 100
    assert pick == "S1" and math.isnan(rows[0]["p_best"])


def test_no_eligible_space_selects_nothing():
    rows = _rows([4, 4], [1.0, 2.0])
    for r in rows:
        r["eligible"] = False
    assert decide_segment(rows, SelectConfig(), "heldout", None, 10) is None
    assert not any(r["selected"] or r["equivalent"] for r in rows)
    assert {r["verdict"] for r in rows} == {None}


def test_curve_rungs_and_the_extrapolation():
    assert curve_rungs(2) == [] and curve_rungs(3) == [] and curve_rungs(4) == [3]
    assert curve_rungs(10) == [3, 5] and curve_rungs(25) == [3, 5, 10, 20]
    # set size 5 at 4 demos, 3 at 16: a line in log n reaching 1 at 64
    assert more_demos([(4, 5), (16, 3)], 8) == 64
    assert more_demos([(4, 3), (16, 3)], 8) is None          # not shrinking
    assert more_demos([(4, 3), (16, 1)], 8) is None          # already one space
    assert more_demos([(10, 9), (20, 8.99)], 9) == 2000      # capped at 100x


def test_the_curve_ends_at_the_selection_and_selection_json_has_the_verdicts(tmp_path):
    spec = SyntheticSpec()
    lib = write_run(tmp_path / "run", spec, 12, seed=1)
    res = select(tmp_path / "run", SelectConfig(abstractions=lib, trends=False,
                                                bootstrap_draws=50, heldout_folds=10), ENG)
    curve = pl.read_parquet(tmp_path / "run" / "selection" / "curve.parquet")
    assert sorted(set(curve["n_folds"])) == [3, 5, 10]
    # demonstration i in fold i mod 10: the first 3 folds hold 0, 1, 2, 10, 11
    assert sorted(set(curve["n_demos"])) == [5, 7, 12]
    last = curve.filter(pl.col("n_folds") == 10).drop("n_folds", "n_demos", "set_size")
    sel = res.selection.select(last.columns)
    assert last.equals(sel)
    verdicts = json.loads((tmp_path / "run" / "selection" / "selection.json").read_text()
                          )["verdicts"]
    for seg in spec.segments:
        v = verdicts[seg]
        rows = res.selection.filter(pl.col("segment") == seg)
        assert v["selected"] == res.chosen[seg]
        assert v["equivalent"] == rows.filter(pl.col("equivalent"))["abstraction"].to_list()
        assert v["verdict"] == rows["verdict"][0] and v["n_folds"] == 10


@pytest.mark.parametrize("flag", [False])
def test_no_learning_curve_writes_an_empty_curve(tmp_path, flag):
    lib = write_run(tmp_path / "run", SyntheticSpec(), 6, seed=1)
    select(tmp_path / "run", SelectConfig(abstractions=lib, trends=False, bootstrap_draws=20,
                                          learning_curve=flag), ENG)
    assert pl.read_parquet(tmp_path / "run" / "selection" / "curve.parquet").height == 0

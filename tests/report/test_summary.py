"""The decision per segment and summary.md, on small exact tables in select's layout."""

from __future__ import annotations

import math

import polars as pl
import pytest

from sas_pipe.report.assemble import segment_order
from sas_pipe.report.summary import sig, signed_pct, summarise, summary_markdown

COLS = ("segment", "abstraction", "motor", "eligible", "n_state", "edf_value", "n_basis",
        "rank_A", "heldout", "e_value", "bic", "rank", "rank_heldout", "rank_paper",
        "rank_bic", "selected", "equivalent", "p_best", "p_not_worse", "excess_lo",
        "excess_median", "excess_hi", "verdict")
NAN = float("nan")


def _table(rows, criterion="heldout"):
    t = pl.DataFrame([dict(zip(COLS, r)) for r in rows], orient="row",
                     schema_overrides={c: pl.Int64 for c in COLS
                                       if c.startswith("rank") or c in ("n_state", "n_basis")})
    return t.with_columns(criterion=pl.lit(criterion), n_demos=pl.lit(20),
                          n_samples=pl.lit(400),
                          score=pl.col({"heldout": "heldout", "paper": "e_value"}[criterion]))


# approach: A scores best, B (fewer state variables) is in its equivalent set and chosen, C is
# consistently worse (out); the paper's e_value ranks C first, BIC agrees with held-out; D's
# motor program is idle. grasp: one space, its fit short of rank. turn: nothing eligible.
TABLE = _table([
    # segment, space, motor, eligible, n_state, edf, n_basis, rank_A, heldout, e_value, bic,
    # rank, rank_heldout, rank_paper, rank_bic, selected, equivalent, p_best, p_not_worse,
    # excess lo, median, hi, verdict
    ("approach", "A", "navigation", True, 8, 40.0, 201, 201, 3000.0, -3.8e8, 10.0,
     1, 1, 2, 1, False, True, 0.6, 1.0, 0.0, 0.0, 0.0, "equivalent"),
    ("approach", "B", "navigation", True, 4, 5.0, 201, 201, 3090.0, -3.7e8, 12.0,
     2, 2, 3, 2, True, True, 0.35, 0.4, -0.01, 0.03, 0.08, "equivalent"),
    ("approach", "C", "navigation", True, 6, 30.0, 201, 201, 4200.0, -3.9e8, 15.0,
     3, 3, 1, 3, False, False, 0.05, 0.01, 0.2, 0.4, 0.6, "equivalent"),
    ("approach", "D", "arm", False, 4, 3.0, 201, 201, 100.0, -4e8, 1.0,
     None, None, None, None, False, False, NAN, NAN, NAN, NAN, NAN, "equivalent"),
    ("grasp", "E", "arm", True, 9, 12.0, 60, 50, 27303.68, -1.2e8, 3.0,
     1, 1, 1, 1, True, True, 1.0, 1.0, 0.0, 0.0, 0.0, "clear"),
    ("grasp", "F", "navigation", False, 6, 2.0, 60, 60, 5.0, -2e8, 1.0,
     None, None, None, None, False, False, NAN, NAN, NAN, NAN, NAN, "clear"),
    ("turn", "E", "arm", False, 9, 12.0, 60, 60, 1.0, -1.0, 1.0,
     None, None, None, None, False, False, NAN, NAN, NAN, NAN, NAN, None),
])
SEGMENTS = ["approach", "grasp", "turn"]
INFO = {"n_demos": 20, "heldout_folds": 20,
        "config": {"bootstrap_draws": 200, "equivalence_alpha": 0.05,
                   "equivalence_draws": "folds"},
        "verdicts": {"approach": {"verdict": "equivalent", "n_folds": 20, "more_demos": 45},
                     "grasp": {"verdict": "clear", "n_folds": 20, "more_demos": None}}}


def _md(table=TABLE, info=INFO, **kw):
    return summary_markdown(summarise(table, SEGMENTS, "heldout", info.get("verdicts")), table,
                            demo_id="d0", run_dir="RUN", deciding="heldout", info=info, **kw)


def test_the_decision_is_selects():
    s = {x.segment: x for x in summarise(TABLE, SEGMENTS, "heldout", INFO["verdicts"])}
    a = s["approach"]
    # chosen = select's `selected` (the compact one), not rank 1
    assert (a.verdict, a.chosen, a.best, a.equivalent) == ("equivalent", "B", "A", ("A", "B"))
    assert [x.abstraction for x in a.spaces] == ["A", "B", "C"]   # eligible, in rank order
    assert a.ineligible == ("D",) and a.p_best == 0.35
    assert a.winners == {"heldout": "A", "e_value": "C", "bic": "A"}
    assert a.more_demos == 45 and a.n_folds == 20
    assert a.space("B").excess == (-0.01, 0.03, 0.08)
    assert a.space("B").excess_full == pytest.approx(0.03)   # (3090 - 3000) / 3000
    g = s["grasp"]
    assert g.chosen == "E" and g.verdict == "clear" and g.space("E").rank_short
    t = s["turn"]
    assert t.chosen is None and t.verdict is None and t.spaces == () and math.isnan(t.p_best)


def test_the_answer_table_comes_first_one_line_per_segment():
    lines = _md().splitlines()
    first = lines.index("| segment | verdict | chosen space | equivalent set | p_best "
                        "| demonstrations |")
    assert not any(line.startswith("|") for line in lines[:first])
    assert lines[first + 2:first + 5] == [
        "| approach | equivalent (~45 demos to separate) | B | A, B | 35% | 20 |",
        "| grasp | clear | E | E | 100% | 20 |",
        "| turn | none eligible | none | none | n/a | 20 |",
    ]


def test_each_segment_ranks_the_eligible_spaces_with_units_and_rounded_numbers():
    md = _md()
    assert "### 1. approach: equivalent, chosen B" in md
    assert ("| 1 | A (best score) | 8 | 40.0 | 3,000 | 0% (0% to 0%) | 60% | 100% | in "
            "| -3.800e8 | 10.00 | full |") in md
    assert ("| 2 | **B** (chosen) | 4 | 5.00 | 3,090 | +3.00% (-1.00% to +8.00%) | 35% | 40% "
            "| in | -3.700e8 | 12.00 | full |") in md
    assert "| 3 | C | 6 | 30.0 | 4,200 | +40.0% (+20.0% to +60.0%) | 5% | 1% | out |" in md
    assert "squared return units" in md
    # ineligible spaces: one line, not in the ranking
    assert "Not eligible (motor program idle in approach): D." in md
    assert "| D |" not in md and " D (" not in md
    assert "| 1 | **E** (chosen) | 9 | 12.0 | 27,300 |" in md
    assert "No space's motor program was active in turn" in md


def test_criteria_disagreement_is_said_in_a_sentence():
    md = _md()
    assert ("The criteria disagree: the paper's in-sample e_value ranks C first (outside the "
            "equivalent set, +40.0% over the best by held-out error); held-out value error "
            "ranks A first.") in md
    grasp = md[md.index("### 2. grasp"):]
    assert "criteria disagree" not in grasp


def test_short_fit_ranks_are_named():
    md = _md()
    assert "**1 of 4 eligible value fits are rank-deficient**" in md
    assert "Rank-deficient value fits (1 of 1; the solve rests on the ridge): E 50 of 60." in md
    assert "| 50 of 60 |" in md
    # the basis functions a fit kept (n_kept, where select writes it) are the reference
    kept = TABLE.with_columns(n_kept=pl.lit(50, pl.Int64))
    assert "rank-deficient" not in _md(kept)


def test_the_rule_is_stated_and_too_few_demonstrations_warned():
    md = _md()
    assert "most compact member of the set: the fewest state variables" in md
    assert "at least 5% of the resamples" in md and "200 bootstrap resamples" in md
    assert "the full fit's held-out error on the folds drawn" in md
    assert "Warning" not in md
    few = _md(info={**INFO, "n_demos": 3, "heldout_folds": 3})
    assert "**Warning: only 3 demonstrations, 3 held-out folds.**" in few
    one = _md(info={**INFO, "n_demos": 1, "heldout_folds": 1})
    assert "no held-out error" in one


def test_figures_are_linked_by_relative_paths():
    md = _md(figures={None: ["figures/learning_curve.png"],
                      "approach": ["figures/heldout_approach.png",
                                   "figures/trends_1_approach.png"]})
    assert "[learning_curve.png](figures/learning_curve.png)" in md
    approach = md[md.index("### 1. approach"):md.index("### 2. grasp")]
    assert ("Figures: [heldout_approach.png](figures/heldout_approach.png), "
            "[trends_1_approach.png](figures/trends_1_approach.png)") in approach


def test_segments_are_in_skill_order():
    table = pl.DataFrame({"segment": ["traverse", "push", "approach", "zz", "grasp"]})
    assert segment_order(table) == ("approach", "grasp", "push", "traverse", "zz")


@pytest.mark.parametrize(("x", "text"), [
    (27303.68, "27,300"), (-384307468.0, "-3.843e8"), (0.0066000598, "0.006600"),
    (1.0, "1.000"), (0.0, "0"), (1.23e-5, "1.230e-5"), (NAN, "n/a"), (999999.0, "1.000e6"),
])
def test_numbers_have_four_significant_digits(x, text):
    assert sig(x) == text


def test_relative_excess_in_percent():
    assert signed_pct(0.111) == "+11.1%" and signed_pct(-0.0205) == "-2.05%"
    assert signed_pct(0.0) == "0%" and signed_pct(NAN) == "n/a"

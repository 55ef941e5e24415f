"""The decision per segment and summary.md, on small exact tables."""

from __future__ import annotations

import math

import polars as pl

from sas_pipe.report.summary import summarise, summary_markdown


def _table(rows):
    cols = ("segment", "abstraction", "motor", "e_value", "bic", "heldout", "e_policy",
            "eligible", "n_demos", "n_samples",
            # select's decision: rank by the deciding criterion (paper: e_value), the
            # ranks by each criterion, margin, margin_rel, near_tie
            "rank", "rank_paper", "rank_bic", "rank_heldout", "margin", "margin_rel",
            "near_tie")
    t = pl.DataFrame([dict(zip(cols, r)) for r in rows],
                     schema_overrides={c: pl.Int64 for c in cols if c.startswith("rank")})
    return t.with_columns(selected=pl.col("rank") == 1, criterion=pl.lit("paper"),
                          score=pl.col("e_value"))


NAN = float("nan")
TABLE = _table([
    # segment, space, motor, e_value, bic, heldout, e_policy, eligible, demos, samples,
    # rank, rank_paper, rank_bic, rank_heldout, margin, margin_rel, near_tie
    ("approach", "A", "navigation", -10.0, 5.0, 3.0, 1.0, True, 2, 40,
     1, 1, 2, 1, 2.5, 0.5, False),
    ("approach", "B", "navigation", -7.5, 4.0, 3.5, 2.0, True, 2, 40,
     2, 2, 1, 2, 2.5, 0.5, False),
    ("approach", "C", "arm", -99.0, 1.0, 1.0, 0.5, False, 2, 40,   # idle motor
     None, None, None, None, NAN, NAN, False),
    ("grasp", "C", "arm", -3.0, 1.0, 1.0, 0.5, True, 2, 30, 1, 1, 1, 1, NAN, NAN, False),
    ("grasp", "A", "navigation", -1.0, 2.0, 2.0, 0.5, False, 2, 30,
     None, None, None, None, NAN, NAN, False),
])


def test_chosen_runner_up_and_margin_are_selects():
    s = {x.segment: x for x in summarise(TABLE, ["approach", "grasp"])}
    a = s["approach"]
    assert (a.chosen, a.motor, a.runner_up) == ("A", "navigation", "B")
    assert a.error == -10.0 and a.runner_up_error == -7.5
    # select's margin_rel (0.5 here), not a ratio report would compute itself (2.5 / 10)
    assert a.margin == 2.5 and a.relative_margin == 0.5
    assert a.n_eligible == 2 and a.n_demos == 2 and a.n_samples == 40
    # the winners are select's rank 1 under each criterion (an ineligible space has none)
    assert a.winners == {"e_value": "A", "bic": "B", "heldout": "A"}
    g = s["grasp"]
    assert g.chosen == "C" and g.runner_up is None and math.isnan(g.margin)


def test_near_ties_are_selects_flags():
    flagged = TABLE.with_columns(near_tie=pl.col("segment") == "approach")
    assert summarise(flagged, ["approach"])[0].near_ties == ("B",)
    # numbers within any tolerance are not a near-tie unless select says so
    close = TABLE.with_columns(pl.when(pl.col("abstraction") == "B").then(-9.99999)
                               .otherwise(pl.col("e_value")).alias("e_value"))
    assert summarise(close, ["approach"])[0].near_ties == ()


def test_no_eligible_space():
    t = TABLE.filter(pl.col("segment") == "grasp").with_columns(
        eligible=pl.lit(False), selected=pl.lit(False), rank=pl.lit(None, pl.Int64),
        rank_paper=pl.lit(None, pl.Int64), rank_bic=pl.lit(None, pl.Int64),
        rank_heldout=pl.lit(None, pl.Int64))
    g = summarise(t, ["grasp"])[0]
    assert g.chosen is None and g.runner_up is None
    assert g.winners == {"e_value": None, "bic": None, "heldout": None}


def test_markdown_tables():
    md = summary_markdown(summarise(TABLE, ["approach", "grasp"]), TABLE, demo_id="d0",
                          run_dir="RUN")
    assert "| approach | A | navigation | -10 | n/a | B | -7.5 | 2.5 | 0.5 | - |" in md
    assert "| grasp | C | arm | -3 | n/a | none | n/a | n/a | n/a | - |" in md
    assert "| approach | A | B * | A |" in md  # bic disagrees: marked
    assert "| **A** | navigation | yes |" in md
    assert "| C | arm | no (motor idle) |" in md
    # with select's bootstrap win rates: shown for the chosen space and in the rankings
    won = TABLE.with_columns(win_rate=pl.when(pl.col("abstraction") == "A").then(0.87)
                             .otherwise(0.13))
    md2 = summary_markdown(summarise(won, ["approach"]), won, demo_id="d0", run_dir="RUN")
    assert "| approach | A | navigation | -10 | 87% | B |" in md2
    assert "| 13% |" in md2
    # every row of the table appears in the rankings
    assert md.count("| navigation |") + md.count("| arm |") >= TABLE.height

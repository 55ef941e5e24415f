"""The decision per segment, as select wrote it in the selection table, and its markdown summary.

Nothing of the decision is recomputed here: the chosen space is select's `selected` row, the
runner-up its rank 2, the margin and relative margin its `margin` and `margin_rel`, the
near-ties its `near_tie` flags, the winner under each criterion its `rank_<criterion>` 1. Every
criterion is lower-is-better (the paper's e_value, a BIC, a held-out error); they are shown side
by side so a disagreement between criteria is visible, not hidden.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import polars as pl

from sas_pipe.model.config import CRITERION_COLUMNS
from sas_pipe.report.model import SegmentSummary

DECIDING = "e_value"
# The selection criteria select reports side by side (docs/select.md), by column: the paper's
# value error, a BIC of the value fit, the held-out error. e_policy scores the policy fit
# and is shown in the rankings, but it chooses nothing.
CRITERIA = tuple(CRITERION_COLUMNS.values())
RANK_COLUMNS = {col: f"rank_{crit}" for crit, col in CRITERION_COLUMNS.items()}
# Shown in the rankings where the table has them: the policy fit's errors and ridge, the value
# fit's effective degrees of freedom, and the bootstrap win rates (higher is better).
EXTRA = ("e_policy", "heldout_policy", "policy_ridge", "edf_value", "win_rate")
SHOWN = CRITERIA + EXTRA


def criteria_columns(table: pl.DataFrame, deciding: str = DECIDING,
                     names: tuple[str, ...] = CRITERIA) -> list[str]:
    """The criteria present in the table, the deciding one first."""
    present = [c for c in names if c in table.columns]
    return ([deciding] if deciding in table.columns else []) + [c for c in present
                                                                 if c != deciding]


def _first(rows: pl.DataFrame) -> dict | None:
    return rows.row(0, named=True) if rows.height else None


def summarise(table: pl.DataFrame, segments: Iterable[str], deciding: str = DECIDING
              ) -> list[SegmentSummary]:
    """One SegmentSummary per segment of `segments` found in the selection table."""
    crits = criteria_columns(table, deciding)
    out = []
    for seg in segments:
        rows = table.filter(pl.col("segment") == seg).sort("rank", nulls_last=True,
                                                          maintain_order=True)
        if rows.height == 0:
            continue
        chosen = _first(rows.filter(pl.col("selected")))
        runner = _first(rows.filter(pl.col("rank") == 2))
        winners = {c: (_first(rows.filter(pl.col(RANK_COLUMNS[c]) == 1)) or {}).get(
            "abstraction") for c in crits}
        ties = tuple(rows.filter(pl.col("near_tie") & ~pl.col("selected"))["abstraction"])
        out.append(SegmentSummary(
            segment=seg,
            chosen=chosen["abstraction"] if chosen else None,
            motor=chosen.get("motor") if chosen else None,
            error=_f(chosen, "score"),
            runner_up=runner["abstraction"] if runner else None,
            runner_up_error=_f(runner, "score"),
            margin=_f(chosen, "margin"),
            relative_margin=_f(chosen, "margin_rel"),
            criteria={c: _f(chosen, c) for c in crits},
            winners=winners,
            near_ties=ties if chosen else (),
            n_eligible=int(rows["eligible"].sum()),
            n_demos=int(chosen.get("n_demos") or 0) if chosen else 0,
            n_samples=int(chosen.get("n_samples") or 0) if chosen else 0,
            win_rate=_f(chosen, "win_rate"),
        ))
    return out


def _f(row: dict | None, col: str) -> float:
    if row is None or row.get(col) is None:
        return float("nan")
    return float(row[col])


def _num(x: float) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x:.9g}"


def _pct(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.0f}%"


def summary_markdown(summaries: list[SegmentSummary], table: pl.DataFrame, *, demo_id: str,
                     run_dir: str, deciding: str = DECIDING) -> str:
    """The summary table, the criteria side by side, and each segment's ranking."""
    crits = criteria_columns(table, deciding)
    n_demos = max((s.n_demos for s in summaries), default=0)
    lines = [
        "# sas-pipe: sensorimotor abstraction selection",
        "",
        f"Run `{run_dir}`: {n_demos} demonstration(s); the timeline shows `{demo_id}`.",
        (f"Deciding criterion: `{deciding}` (lower is better). Margin = runner-up's `{deciding}` "
         "minus the chosen space's; relative margin = select's `margin_rel`, the margin over "
         "the scale select judges near-ties on (the chosen fit's weighted residual for "
         "e_value, its score for heldout, none for bic)."),
        "",
        "## Chosen space per segment",
        "",
        ("Win rate = the share of bootstrap resamples of the demonstrations (select's "
         "`win_rate`) in which the chosen space also ranks first; a near-tie is a rival that "
         "wins a fair share of them."),
        "",
        (f"| segment | chosen space | motor | {deciding} | win rate | runner-up "
         f"| runner-up {deciding} | margin | relative margin | near-ties |"),
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for s in summaries:
        lines.append(
            f"| {s.segment} | {s.chosen or 'none'} | {s.motor or 'n/a'} | {_num(s.error)} "
            f"| {_pct(s.win_rate)} | {s.runner_up or 'none'} | {_num(s.runner_up_error)} "
            f"| {_num(s.margin)} | {_num(s.relative_margin)} "
            f"| {', '.join(s.near_ties) or '-'} |")
    lines += ["", "## The criteria side by side", "",
              ("Winner under each criterion (eligible spaces only); * marks a disagreement "
              f"with `{deciding}`."), "",
              "| segment | " + " | ".join(crits) + " |",
              "| --- |" + " --- |" * len(crits)]
    for s in summaries:
        cells = []
        for c in crits:
            w = s.winners.get(c)
            cells.append(f"{w or 'n/a'}{' *' if w and s.chosen and w != s.chosen else ''}")
        lines.append(f"| {s.segment} | " + " | ".join(cells) + " |")
    shown = criteria_columns(table, deciding, SHOWN)
    lines += ["", "## Ranking per segment", ""]
    for s in summaries:
        rows = table.filter(pl.col("segment") == s.segment).sort(["rank", deciding],
                                                                 nulls_last=True)
        lines += [f"### {s.segment}", "",
                  "| space | motor | eligible | " + " | ".join(shown) + " |",
                  "| --- | --- | --- |" + " --- |" * len(shown)]
        for r in rows.iter_rows(named=True):
            name = f"**{r['abstraction']}**" if r["abstraction"] == s.chosen else r["abstraction"]
            elig = "yes" if r["eligible"] else "no (motor idle)"
            lines.append(f"| {name} | {r.get('motor', '')} | {elig} | "
                         + " | ".join(_pct(_f(r, c)) if c == "win_rate" else _num(_f(r, c))
                                      for c in shown) + " |")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"

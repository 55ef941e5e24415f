"""One printable line per segment: the verdict, the selected space, the spaces equivalent to it."""

from __future__ import annotations

import math

import polars as pl

from sas_pipe.artifacts.selection import core_passed_over


def _criterion_of(selection: pl.DataFrame, asked: str) -> str:
    if "criterion" in selection.columns and selection.height:
        return str(selection["criterion"][0])
    return asked


def choice_lines(selection: pl.DataFrame, criterion: str = "heldout",
                 best_by: str = "sum") -> list[str]:
    """Lines like 'approach: DoorBlob (clear: no other space is equivalent; heldout 5.7e+07,
    best in 93% of resamples)' in segment order, after a note when the asked criterion could
    not be computed. `best_by`: select's (the core around the fold majority's best with
    majority_core)."""
    centre = "the fold majority's best" if best_by == "majority_core" else "the best"
    used = _criterion_of(selection, criterion)
    lines = []
    if used != criterion:
        lines.append(f"note: the {criterion} criterion needs 2 or more demonstrations; "
                     f"chosen by {used} (in-sample e_value)")
    for segment in dict.fromkeys(selection["segment"].to_list()):
        rows = selection.filter(selection["segment"] == segment)
        best = rows.filter(rows["selected"])
        if best.height == 0:
            if rows["n_samples"].max() == 0:
                why = "empty segment"
            elif rows["eligible"].any():
                why = f"no {used} score"
            else:
                why = "no eligible abstraction"
            lines.append(f"{segment}: none ({why})")
            continue
        b = best.row(0, named=True)
        verdict = b.get("verdict") or "undecided"
        others = rows.filter(rows["equivalent"] & ~rows["selected"])["abstraction"].to_list()
        pb = b.get("p_best")
        won = (f", best in {100 * pb:.0f}% of resamples"
               if pb is not None and math.isfinite(pb) else "")
        score = f"{used} {b['score']:.4g}"
        if verdict == "clear":
            lines.append(f"{segment}: {b['abstraction']} (clear: no other space is equivalent; "
                         f"{score}{won})")
        else:
            n_set, n_elig = len(others) + 1, int(rows["eligible"].sum())
            what = f"equivalent to {', '.join(others)}" if others else "no other space close"
            passed = {"n_state", "edf_value"} <= set(rows.columns) and core_passed_over(
                (b["n_state"], b["edf_value"]),
                rows.filter(rows["equivalent"]).select("n_state", "edf_value").rows())
            which = (f"the most compact of those worse than {centre} on at most half of "
                     "the folds" if passed else "the most compact")
            lines.append(f"{segment}: {b['abstraction']} ({verdict}: {what}; {n_set} of "
                         f"{n_elig} eligible in the set, this one {which}; "
                         f"{score}{won})")
        if b["n_samples"] < b["n_basis"]:
            # fewer equations than unknowns: the weights are whatever the ridge makes them
            lines.append(f"note: {segment}: the fit rests on {b['n_samples']} samples for "
                         f"{b['n_basis']} basis functions; record more demonstrations, or use "
                         "--basis linear")
    return lines


def space_lines(selection: pl.DataFrame) -> list[str]:
    """One line per (segment, abstraction) (`-v`): its rank and score by the criterion that
    selected, or why it was not ranked."""
    lines = []
    for r in selection.iter_rows(named=True):
        if r["rank"] is not None:
            what = f"rank {r['rank']}, {r['criterion']} {r['score']:.6g}"
        elif not r["n_samples"]:
            what = "no samples"
        elif not r["eligible"]:
            what = "not eligible (motor program inactive)"
        else:
            what = f"no {r['criterion']} score"
        lines.append(f"  {r['segment']}: {r['abstraction']}: {what}")
    return lines

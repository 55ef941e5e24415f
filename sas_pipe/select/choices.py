"""One printable line per segment: the chosen space, its score, the margin and near-ties."""

from __future__ import annotations

import polars as pl


def choice_lines(selection: pl.DataFrame, criterion: str = "paper") -> list[str]:
    """Lines like 'approach: DoorBlob (paper -5.7e+07, margin 115)' in segment order."""
    lines = []
    for segment in dict.fromkeys(selection["segment"].to_list()):
        rows = selection.filter(selection["segment"] == segment)
        best = rows.filter(rows["selected"])
        if best.height == 0:
            if rows["n_samples"].max() == 0:
                why = "empty segment"
            elif rows["eligible"].any():
                why = f"no {criterion} score: the held-out error needs 2 or more demonstrations"
            else:
                why = "no eligible abstraction"
            lines.append(f"{segment}: none ({why})")
            continue
        b = best.row(0, named=True)
        ties = rows.filter(rows["near_tie"] & ~rows["selected"])["abstraction"].to_list()
        margin = f"margin {b['margin']:.6g}" if b["margin"] == b["margin"] else "no runner-up"
        tie = f", near-tie with {', '.join(ties)}" if ties else ""
        lines.append(f"{segment}: {b['abstraction']} ({criterion} {b['score']:.6g}, {margin}{tie})")
    return lines

"""The tables of docs/reproduction.md, from a run's selection (read with polars).

    python benchmarks/reproduction_tables.py RUN_DIR

Prints, in markdown: the chosen space per segment under each criterion (heldout, the paper's
in-sample `e_value`, BIC) with its bootstrap win rate and the number of eligible spaces per
motor program; where the paper's own choice (Section V.A, quoted below) ranks under each
criterion; and the near-ties of the default choice. Only eligible rows are ranked.
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, Python puts benchmarks/ first on sys.path, where benchmarks/select.py would
# shadow the standard library's `select` module (imported by subprocess, hence by polars).
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import polars as pl

# The paper's reported choices (Konidaris and Barto, Section V.A): what this page compares with.
PAPER = {"approach": "DoorBlob", "grasp": "ArmHandleBlob", "turn": "ArmHandleBlob",
         "reposition": "ArmHandleBlob", "push": "DoorHandleBlob", "traverse": "SonarHole"}
CRITERIA = (("heldout", "heldout (default)"), ("paper", "paper criterion (`e_value`)"),
            ("bic", "bic"))


def pct(v) -> str:
    return "n/a" if v is None else f"{100 * v:.1f}%".replace(".0%", "%")


def main() -> None:
    if len(sys.argv) != 2:
        sys.exit("usage: python benchmarks/reproduction_tables.py RUN_DIR")
    sel = pl.read_parquet(Path(sys.argv[1]) / "selection" / "selection.parquet")
    el = sel.filter(pl.col("eligible")).sort("segment_index")
    segments = el.select("segment").unique(maintain_order=True).to_series().to_list()
    head = " | ".join(f"{name} | win rate" for _, name in CRITERIA)
    print(f"| segment | paper (V.A) | {head} | eligible spaces |")
    print("| --- | --- |" + " --- | --- |" * len(CRITERIA) + " --- |")
    for seg in segments:
        rows = el.filter(pl.col("segment") == seg)
        cells = []
        for key, _ in CRITERIA:
            best = rows.filter(pl.col(f"rank_{key}") == 1).row(0, named=True)
            cells += [best["abstraction"], pct(best[f"win_rate_{key}"])]
        motors = rows.group_by("motor").len().sort("motor")
        count = ", ".join(f"{m} {n}" for m, n in motors.iter_rows())
        print(f"| {seg} | {PAPER[seg]} | " + " | ".join(cells) + f" | {rows.height} ({count}) |")
    print("\n| segment | paper's choice | rank heldout | rank paper | rank bic |")
    print("| --- | --- | ---: | ---: | ---: |")
    for seg in segments:
        rows = el.filter(pl.col("segment") == seg)
        hit = rows.filter(pl.col("abstraction") == PAPER[seg])
        if hit.height == 0:
            print(f"| {seg} | {PAPER[seg]} | not eligible | | |")
            continue
        r = hit.row(0, named=True)
        print(f"| {seg} | {PAPER[seg]} | {r['rank_heldout']} of {rows.height} | "
              f"{r['rank_paper']} | {r['rank_bic']} |")
    print("\n| segment | near-ties of the heldout choice | heldout margin / abs(error) |")
    print("| --- | --- | ---: |")
    for seg in segments:
        rows = el.filter(pl.col("segment") == seg)
        ties = rows.filter(pl.col("near_tie") & (pl.col("rank_heldout") > 1)).sort(
            "rank_heldout")["abstraction"].to_list()
        best = rows.filter(pl.col("rank_heldout") == 1).row(0, named=True)
        print(f"| {seg} | {', '.join(ties) or 'none'} | {best['margin_rel']:.3g} |")


if __name__ == "__main__":
    main()

"""The tables of docs/reproduction.md, from a run's selection (read with polars).

    python benchmarks/reproduction_tables.py RUN_DIR            # the selection's tables
    python benchmarks/reproduction_tables.py RUN_DIR --last50   # and the paper's Fig. 4b view

Prints, in markdown: the chosen space per segment under each criterion (heldout, the paper's
in-sample `e_value`, BIC) with its bootstrap win rate and the number of eligible spaces per
motor program; where the paper's own choice (Section V.A, quoted below) ranks under each
criterion; and the near-ties of the default choice. Only eligible rows are ranked.

--last50 (the run must have been selected with trends): the paper's "last 50 samples" view
from trends.parquet, the in-sample e_value after each step with the demonstrations aligned at
the segment's end; per segment, the five eligible spaces with the lowest mean excess over the
lowest error at each of the last 50 steps, the steps at which each is the lowest, and its error
49 steps before the end. (Was benchmarks/trends_last50.py.)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

# Run as a script, Python puts benchmarks/ first on sys.path, where benchmarks/select.py would
# shadow the standard library's `select` module (imported by subprocess, hence by polars).
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import polars as pl

from sas_pipe.artifacts.selection import load_selection, load_trends

# The paper's reported choices (Konidaris and Barto, Section V.A): what this page compares with.
PAPER = {"approach": "DoorBlob", "grasp": "ArmHandleBlob", "turn": "ArmHandleBlob",
         "reposition": "ArmHandleBlob", "push": "DoorHandleBlob", "traverse": "SonarHole"}
CRITERIA = (("heldout", "heldout (default)"), ("paper", "paper criterion (`e_value`)"),
            ("bic", "bic"))


def pct(v) -> str:
    return "n/a" if v is None else f"{100 * v:.1f}%".replace(".0%", "%")


def last50(run: Path, el: pl.DataFrame, segments: list[str]) -> None:
    """The paper's Fig. 4b: the last 50 samples of every eligible space's error trend."""
    t = load_trends(run).join(
        el.select("segment", "abstraction"), on=["segment", "abstraction"])
    tail = t.filter(pl.col("steps_to_end") < 50)
    lowest = pl.col("error").min().over("segment", "step")
    tail = tail.with_columns((pl.col("error") - lowest).alias("excess"),
                             (pl.col("error") == lowest).alias("lowest"))
    print("\n| segment | space | mean excess, last 50 | steps lowest of 50 | error at 49 |")
    print("| --- | --- | ---: | ---: | ---: |")
    for seg in segments:
        g = (tail.filter(pl.col("segment") == seg).group_by("abstraction")
             .agg(pl.col("excess").mean().alias("excess"), pl.col("lowest").sum().alias("n"),
                  pl.col("error").filter(pl.col("steps_to_end") == 49).first().alias("e49"))
             .sort("excess").head(5))
        for r in g.iter_rows(named=True):
            e49 = "n/a" if r["e49"] is None else f"{r['e49']:.4g}"
            print(f"| {seg} | {r['abstraction']} | {r['excess']:.4g} | {r['n']} | {e49} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--last50", action="store_true",
                    help="also the last 50 samples of the error trends (needs trends.parquet)")
    args = ap.parse_args()
    sel = load_selection(args.run_dir)
    el = sel.filter(pl.col("eligible")).sort("segment_index")
    segments = el.select("segment").unique(maintain_order=True).to_series().to_list()
    head = " | ".join(f"{name} | win rate" for _, name in CRITERIA)
    print(f"| segment | paper (V.A) | {head} | eligible spaces |")
    print("| --- | --- |" + " --- | --- |" * len(CRITERIA) + " --- |")
    for seg in segments:
        rows = el.filter(pl.col("segment") == seg)
        cells = []
        for key, _ in CRITERIA:
            best = rows.filter(pl.col(f"rank_{key}") == 1)
            if best.height == 0:   # not ranked (heldout needs two demonstrations or more)
                cells += ["n/a", "n/a"]
                continue
            best = best.row(0, named=True)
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
        best = rows.filter(pl.col("rank_heldout") == 1)
        margin = f"{best['margin_rel'][0]:.3g}" if best.height else "n/a"
        print(f"| {seg} | {', '.join(ties) or 'none'} | {margin} |")
    if args.last50:
        last50(args.run_dir, el, segments)


if __name__ == "__main__":
    main()

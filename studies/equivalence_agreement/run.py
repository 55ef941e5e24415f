"""Does the chosen space of one set of demonstrations lie in the equivalent set of another?

    python studies/equivalence_agreement/run.py RUN_A RUN_B [RUN_C ...] [--tuning N]

Reads each run's selection/selection.parquet (select ran already; nothing is written) and
prints, per run, the verdict, the chosen space and the equivalent set of every segment (its size
of the eligible spaces), then for every ordered pair of runs (A, B) in how many segments A's
chosen space is in B's equivalent set, and which segments miss; the same for A's rank-1 space.
With --tuning N the pairs among the first N runs (those the test was chosen on) are summed apart
from the pairs involving a later run (held out).
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--tuning", type=int, default=None,
                    help="the first N runs are the ones the test was chosen on")
    args = ap.parse_args()

    import polars as pl

    from sas_pipe.artifacts.selection import selection_dir

    tables = {r.name: pl.read_parquet(selection_dir(r) / "selection.parquet") for r in args.runs}
    first = next(iter(tables.values()))
    segments = (first.select("segment", "segment_index").unique()
                .sort("segment_index")["segment"].to_list())

    def names(t: pl.DataFrame, seg: str, col: pl.Expr) -> list[str]:
        return t.filter((pl.col("segment") == seg) & col)["abstraction"].to_list()

    for name, t in tables.items():
        print(f"== {name}")
        for seg in segments:
            rows = t.filter(pl.col("segment") == seg)
            eq = names(t, seg, pl.col("equivalent"))
            chosen = names(t, seg, pl.col("selected"))
            print(f"  {seg:11s} {rows['verdict'][0] or '-':10s} chosen {chosen[0] if chosen else '-':22s}"
                  f" set {len(eq)}/{rows['eligible'].sum()}: {', '.join(eq)}")
    order = list(tables)
    tuning = set(order[:args.tuning]) if args.tuning else set(order)
    for rule, col in (("chosen", pl.col("selected")), ("rank 1", pl.col("rank") == 1)):
        print(f"== {rule} space of A in the equivalent set of B")
        sums = {"tuning": [], "held out": []}
        for a, b in itertools.permutations(order, 2):
            miss = [s for s in segments
                    if not set(names(tables[a], s, col)) <= set(names(tables[b], s,
                                                                          pl.col("equivalent")))]
            ok = len(segments) - len(miss)
            part = "tuning" if a in tuning and b in tuning else "held out"
            sums[part].append(ok)
            print(f"  {a} in {b}: {ok}/{len(segments)} ({part})"
                  + (f"  misses: {', '.join(miss)}" if miss else ""))
        for part, xs in sums.items():
            if xs:
                print(f"  {part}: {xs}, at least 5 of {len(segments)} in {sum(x >= 5 for x in xs)}"
                      f" of {len(xs)} pairs")
    # does A's answer hold in B, by the verdict A gave (a `clear` verdict claims the most)
    held: dict[str, list[int]] = {}
    for a, b in itertools.permutations(order, 2):
        for s in segments:
            verdict = tables[a].filter(pl.col("segment") == s)["verdict"][0] or "-"
            ok = set(names(tables[a], s, pl.col("selected"))) <= set(
                names(tables[b], s, pl.col("equivalent")))
            held.setdefault(verdict, []).append(int(ok))
    print("== chosen space of A in B's set, by A's verdict (segment pairs)")
    for verdict, xs in sorted(held.items()):
        print(f"  {verdict:10s} {sum(xs)} of {len(xs)}")


if __name__ == "__main__":
    main()

"""Per segment, how the spaces each criterion ranks first, second and last did closed loop.

    python benchmarks/evaluate_table.py RUN_DIR

RUN_DIR: a run evaluated with `sas-pipe evaluate RUN_DIR --spaces all` (every eligible space
from the same held-out starts). Prints, per segment and criterion (heldout, paper, bic): the
successes of its rank-1, rank-2 and last-ranked eligible space, the median over the eligible
spaces, the replay, and the Spearman correlation of the criterion's ranking with success
(RUN/evaluate/criteria.parquet); then the totals over segments.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])


def main() -> None:
    import polars as pl

    from sas_pipe.artifacts.correlation import correlations, success_rates
    from sas_pipe.artifacts.evaluation import load_evaluation
    from sas_pipe.artifacts.selection import load_selection

    run = Path(sys.argv[1])
    ev = load_evaluation(run)
    sel = load_selection(run)
    rates = success_rates(ev.table)
    corr = correlations(ev.table, sel)
    replay = ev.table.filter(pl.col("role") == "replay")
    if replay.filter(pl.col("heldout")).height:
        replay = replay.filter(pl.col("heldout"))
    n = ev.table.filter(pl.col("heldout"))["demo_id"].n_unique()
    totals: dict[str, list[int]] = {}
    for crit, col in (("heldout", "rank_heldout"), ("paper", "rank_paper"), ("bic", "rank_bic")):
        print(f"criterion {crit}: | segment | rank 1 | rank 2 | last | median eligible | "
              "replay | Spearman |")
        tot = [0, 0, 0, 0]
        for seg in dict.fromkeys(rates["segment"].to_list()):
            r = rates.filter(pl.col("segment") == seg)
            s = (sel.filter((pl.col("segment") == seg) & pl.col("eligible")
                            & pl.col(col).is_not_null()).sort(col)
                 .join(r, on=["segment", "abstraction"], how="left"))
            if s.height == 0:
                continue
            picks = [s.row(0, named=True), s.row(min(1, s.height - 1), named=True),
                     s.row(s.height - 1, named=True)]
            # a space the evaluation did not run (not --spaces all) is shown as such
            cells = [f"{p['abstraction']} " + ("not run" if p["successes"] is None else
                                                f"{p['successes']}/{p['rollouts']}")
                     for p in picks]
            med = float(r["successes"].median())
            rep = replay.filter(pl.col("segment") == seg)["success"]
            c = corr.filter((pl.col("segment") == seg) & (pl.col("criterion") == crit))
            rho = c["spearman"][0] if c.height else float("nan")
            print(f"| {seg} | " + " | ".join(cells) + f" | {med:g}/{n} ({r.height} spaces) | "
                  f"{int(rep.sum())}/{rep.len()} | {rho:+.2f} |")
            for i, p in enumerate(picks):
                tot[i] += p["successes"] or 0
            tot[3] += int(rep.sum())
        totals[crit] = tot
        print(f"| total | {tot[0]} | {tot[1]} | {tot[2]} | | {tot[3]} | |")
        print()


if __name__ == "__main__":
    main()

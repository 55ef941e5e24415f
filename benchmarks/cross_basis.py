"""Choose by one run's criteria, act with another run's policies: what the pairing would do.

    python benchmarks/cross_basis.py RANK_RUN POLICY_RUN

Both runs hold the same feature tables (one a copy of the other) and differ only in select's
options, e.g. RANK_RUN selected with the default rbf basis and POLICY_RUN with `--basis linear`.
POLICY_RUN must have been evaluated with `sas-pipe evaluate --spaces all`, so every eligible
space's policy has closed-loop successes from the same held-out starts. For each segment and
criterion (heldout, paper, bic) this prints RANK_RUN's rank-1 space and how POLICY_RUN's policy
in that space did, the median over POLICY_RUN's spaces, and the Spearman correlation between
RANK_RUN's criterion and POLICY_RUN's successes. It answers "would the paper's RBF value fit
still choose well if the policy were fitted in another basis?" without writing that option:
the policy fit does not depend on the value basis, so POLICY_RUN's rollouts are exactly what
such a pairing would run. (`sas-pipe select --policy-basis linear` now fits that pairing in one
run: the rbf value fit and selection, the linear basis' policies.)
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])


def main() -> None:
    import polars as pl

    from sas_pipe.evaluate.correlate import correlations, success_rates
    from sas_pipe.evaluate.stage import load_evaluation
    from sas_pipe.select.outputs import load_selection

    if len(sys.argv) != 3:
        sys.exit("usage: cross_basis.py RANK_RUN POLICY_RUN")
    rank_run, policy_run = Path(sys.argv[1]), Path(sys.argv[2])
    sel = load_selection(rank_run)
    own = load_selection(policy_run)
    ev = load_evaluation(policy_run)
    rates = success_rates(ev.table)
    corr = correlations(ev.table, sel)
    corr_own = correlations(ev.table, own)
    n = ev.table.filter(pl.col("heldout"))["demo_id"].n_unique()
    print(f"ranked by {rank_run}, policies of {policy_run} ({n} held-out starts)")
    for crit, col in (("heldout", "rank_heldout"), ("paper", "rank_paper"), ("bic", "rank_bic")):
        print(f"criterion {crit}: | segment | {rank_run.name} rank 1 | {policy_run.name} rank 1 "
              f"| median | Spearman ({rank_run.name} criterion) | Spearman "
              f"({policy_run.name} criterion) |")
        tot = [0, 0]
        for seg in dict.fromkeys(rates["segment"].to_list()):
            r = rates.filter(pl.col("segment") == seg)
            cells = []
            for i, s in enumerate((sel, own)):
                top = (s.filter((pl.col("segment") == seg) & pl.col("eligible")
                                & pl.col(col).is_not_null()).sort(col).head(1)
                       .join(r, on=["segment", "abstraction"], how="left"))
                if top.height == 0 or top["successes"][0] is None:
                    cells.append("not run")
                    continue
                tot[i] += int(top["successes"][0])
                cells.append(f"{top['abstraction'][0]} {top['successes'][0]}/{top['rollouts'][0]}")
            rhos = []
            for c in (corr, corr_own):
                c = c.filter((pl.col("segment") == seg) & (pl.col("criterion") == crit))
                rho = c["spearman"][0] if c.height else math.nan
                rhos.append("n/a" if not math.isfinite(rho) else
                            f"{rho:+.2f} (p {c['p_value'][0]:.2f})")
            print(f"| {seg} | " + " | ".join(cells) + f" | {float(r['successes'].median()):g}/{n} "
                  f"({r.height} spaces) | " + " | ".join(rhos) + " |")
        print(f"| total | {tot[0]} | {tot[1]} | | | |")
        print()


if __name__ == "__main__":
    main()

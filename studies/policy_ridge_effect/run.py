"""What a policy-fit setting does closed loop: the same spaces, the same starts, two settings.

    python studies/policy_ridge_effect/run.py RUN_A RUN_B [--segments approach,grasp]

RUN_A and RUN_B: the same training features selected with two policy settings (for example
`sas-pipe select RUN_A --criterion paper --policy-ridge 1e-8`, the old constant, and the
default grid choice in RUN_B; or `--policy-weighting rho` against `uniform`), both evaluated
from the same held-out starts. For every (segment, space) evaluated in both, on the starts
both ran: successes under each, the policy ridge, the in-sample e_policy (the paper's,
rho-weighted, whatever the fit's weighting) and the held-out action error of each selection
(weighted as that fit is), and the median end distance of the rollouts from the demonstrated
end state (base for navigation, wrist marker otherwise). The value fit is the same in both,
so only the policy differs.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder


def main() -> None:
    import argparse

    import polars as pl

    from sas_pipe.artifacts.evaluation import load_evaluation
    from sas_pipe.artifacts.selection import load_selection

    ap = argparse.ArgumentParser()
    ap.add_argument("run_a", type=Path)
    ap.add_argument("run_b", type=Path)
    ap.add_argument("--segments", default=None)
    args = ap.parse_args()
    a_run, b_run = args.run_a, args.run_b
    keys = ["segment", "abstraction", "demo_id"]
    end = (pl.when(pl.col("motor") == "navigation").then(pl.col("end_dist_base_m"))
           .otherwise(pl.col("end_dist_wrist_m")))
    ta = load_evaluation(a_run).table.filter(pl.col("role") != "replay").select(
        *keys, pl.col("success").alias("ok_a"), end.alias("end_a"))
    tb = load_evaluation(b_run).table.filter(pl.col("role") != "replay").select(
        *keys, pl.col("success").alias("ok_b"), end.alias("end_b"))
    both = ta.join(tb, on=keys, how="inner")
    if args.segments:
        both = both.filter(pl.col("segment").is_in(args.segments.split(",")))
    cols = ["segment", "abstraction", "policy_ridge", "e_policy", "heldout_policy"]
    sa = load_selection(a_run).select(cols)
    sb = load_selection(b_run).select(cols)
    agg = (both.group_by("segment", "abstraction")
           .agg(pl.col("ok_a").sum(), pl.col("ok_b").sum(), pl.len().alias("starts"),
                pl.col("end_a").median(), pl.col("end_b").median())
           .join(sa, on=["segment", "abstraction"]).join(sb, on=["segment", "abstraction"],
                                                          suffix="_b")
           .sort("segment", "abstraction"))
    print("| segment | space | starts | ridge A | successes A | ridge B | successes B | "
          "e_policy A | e_policy B | held-out action error A | B | median end distance "
          "A | B (m) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in agg.iter_rows(named=True):
        print(f"| {r['segment']} | {r['abstraction']} | {r['starts']} | {r['policy_ridge']:.0e} "
              f"| {r['ok_a']} | {r['policy_ridge_b']:.0e} | {r['ok_b']} | {r['e_policy']:.3f} "
              f"| {r['e_policy_b']:.3f} | {r['heldout_policy']:.3f} "
              f"| {r['heldout_policy_b']:.3f} | {r['end_a']:.3f} | {r['end_b']:.3f} |")
    print(f"total: A {int(agg['ok_a'].sum())}, B {int(agg['ok_b'].sum())} of "
          f"{int(agg['starts'].sum())} rollouts over {agg.height} (segment, space) pairs; "
          f"B better in {int((agg['ok_b'] > agg['ok_a']).sum())}, worse in "
          f"{int((agg['ok_b'] < agg['ok_a']).sum())}")


if __name__ == "__main__":
    main()

"""Would another set rule or choice rule make the chosen space hold across sets of demonstrations?

    python studies/equivalence_agreement/variants.py FOLDS_A.parquet FOLDS_B.parquet ... [--tuning N]

Each FOLDS file is dump_folds.py's output for one set of 20 demonstrations (each space's 20
held-out fold errors). Every rule below is applied offline to every set, with its own bootstrap
of the folds (200 resamples, seed 0) for p_best, and the chosen space of each set is looked up
in every other set's equivalent set, as run.py does with select's own outputs:

- sum: select's default (best by summed fold error; in when the sign test does not find it
  worse at 0.05, or p_best >= 0.05; chosen the most compact member);
- log: the same on the log of each fold's error (best and p_best by the summed log error);
- sum_nopb: the sum rule without the p_best clause;
- holm: the sum rule with Holm's correction over the spaces compared with the best;
- core: the sum rule's set, chosen the most compact member worse than the best on at most half
  of the folds.
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np
import polars as pl
from scipy.stats import binom

RULES = ("sum", "log", "sum_nopb", "holm", "core")
ALPHA = 0.05


def decide(rows: list[dict], rule: str, rng: np.random.Generator) -> tuple[str, set[str], int]:
    """(chosen, equivalent set, eligible count) of one segment's eligible rows under `rule`."""
    e = np.array([r["folds"] for r in rows])
    m = np.log(e) if rule == "log" else e
    n = e.shape[1]
    best = int(np.argmin(m.sum(1)))
    draws = m[:, rng.integers(0, n, size=(200, n))].sum(2)
    p_best = np.bincount(np.argmin(draws, 0), minlength=len(rows)) / 200
    worse, compared = (e > e[best]).sum(1), (e != e[best]).sum(1)
    p = np.array([binom.sf(w - 1, c, 0.5) if c else 1.0 for w, c in zip(worse, compared)])
    out = np.zeros(len(rows), dtype=bool)
    if rule == "holm":
        order = sorted((i for i in range(len(rows)) if i != best), key=lambda i: p[i])
        for j, i in enumerate(order):
            if p[i] >= ALPHA / (len(order) - j):
                break
            out[i] = True
    else:
        out = p < ALPHA
    out[best] = False
    inset = ~out | ((p_best >= ALPHA) if rule != "sum_nopb" else False)
    members = [i for i in range(len(rows)) if inset[i]]
    if rule == "core":
        members = [i for i in members if i == best or worse[i] <= compared[i] / 2] or members
    pick = min(members, key=lambda i: (rows[i]["n_state"], rows[i]["edf"], -p_best[i]))
    return rows[pick]["abstraction"], {rows[i]["abstraction"] for i in inset.nonzero()[0]}, len(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folds", nargs="+", type=Path)
    ap.add_argument("--tuning", type=int, default=0,
                    help="the first N sets were looked at before; the pairs with a later one "
                         "are counted apart")
    args = ap.parse_args()
    tables = {f.stem: pl.read_parquet(f) for f in args.folds}
    segments = list(dict.fromkeys(next(iter(tables.values()))["segment"].to_list()))
    names = list(tables)
    for rule in RULES:
        rng = np.random.default_rng(0)
        sets = {s: {g: decide(t.filter((pl.col("segment") == g) & pl.col("eligible")).to_dicts(),
                              rule, rng) for g in segments} for s, t in tables.items()}
        line = []
        tuned = set(names[:args.tuning])
        every = list(itertools.permutations(names, 2))
        for part, group in (("all", every),
                            ("tuning", [(a, b) for a, b in every if {a, b} <= tuned]),
                            ("with a later set", [(a, b) for a, b in every
                                                  if not {a, b} <= tuned])):
            pairs = [sum(sets[a][g][0] in sets[b][g][1] for g in segments) for a, b in group]
            if pairs:
                line.append(f"{part} {sum(p >= 5 for p in pairs)}/{len(pairs)}"
                            f" ({sum(pairs)}/{len(segments) * len(pairs)} segments)")
        undecided = sum(len(sets[s][g][1]) > sets[s][g][2] / 2 for s in names for g in segments)
        print(f"{rule:9s} pairs at >= 5 of {len(segments)}: {', '.join(line)};"
              f" sets holding most eligible spaces {undecided} of {len(names) * len(segments)}")


if __name__ == "__main__":
    main()

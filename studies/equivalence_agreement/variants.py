"""Would another set rule or choice rule make the chosen space hold across sets of demonstrations?

    python studies/equivalence_agreement/variants.py FOLDS_A.parquet FOLDS_B.parquet ... [--tuning N]
        [--among STEM,STEM,...] [--involving STEM,...] [--seed S] [--rules R,R,...] [--show]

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
  of the folds (select's default, `--choose-from core`).

The core rule with a best that a few catastrophic demonstrations cannot decide (the sign test
against that best, the p_best clause with p_best computed the way the best is chosen, on each
draw's folds, and the core choice kept):

- majority: the best is the space better than each other on the most pairs of spaces by fold
  majority (Copeland: +1 a pair it is lower on more of the folds, -1 a pair it is higher; ties
  by summed error);
- borda: the least mean rank over the folds (each fold ranks the spaces; ties by summed error);
- median: the least median over the folds of the error relative to the fold's least error;
- trim: the least sum of those relative errors without each space's 10 % largest;
- logbest: the least summed log error chooses the best; p_best as core's (summed error);
- logcore: the best and p_best by the summed log error.

The same robust bests for the choice only (`*_choice`): the set as core's (the sign test
against the least summed error, p_best by it), the chosen space the most compact member of
the robust best's core (it and the members worse than it on at most half of the folds).
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np
import polars as pl
from scipy.stats import binom

RULES = ("sum", "log", "sum_nopb", "holm", "core", "majority", "borda", "median", "trim",
         "logbest", "logcore", "majority_choice", "median_choice", "logbest_choice")
ALPHA = 0.05
# the rule's way of choosing the best space (and of scoring p_best's draws); the others sum
BEST_BY = {"log": "log", "majority": "majority", "borda": "borda", "median": "median",
           "trim": "trim", "logbest": "log", "logcore": "log"}
PBEST_BY = {**BEST_BY, "logbest": "sum"}
CORE = ("core", "majority", "borda", "median", "trim", "logbest", "logcore")
# the set as core's; only the core the choice is made from is around another best
CHOICE_BY = {"majority_choice": "majority", "median_choice": "median", "logbest_choice": "log"}


def order(e: np.ndarray, by: str, rel: np.ndarray) -> np.ndarray:
    """The spaces (rows of e, one column a fold) from the best to the worst by `by`; every
    order breaks ties by the summed error. rel: e divided by each fold's least error (over
    the segment's eligible spaces on all folds, so a draw's folds keep their scale)."""
    total = e.sum(1)
    if by == "sum":
        key = total
    elif by == "log":
        key = np.log(e).sum(1)
    elif by == "majority":
        less = (e[:, None, :] < e[None, :, :]).sum(2)          # [i, j]: folds i is lower on
        key = -np.sign(less - less.T).sum(1)
    elif by == "borda":
        key = e.argsort(0).argsort(0).sum(1)
    elif by == "median":
        key = np.median(rel, 1)
    elif by == "trim":
        keep = rel.shape[1] - round(0.1 * rel.shape[1])
        key = np.sort(rel, 1)[:, :keep].sum(1)
    else:
        raise ValueError(by)
    return np.lexsort((total, key))


def decide(rows: list[dict], rule: str, rng: np.random.Generator) -> tuple[str, set[str], int]:
    """(chosen, equivalent set, eligible count) of one segment's eligible rows under `rule`."""
    e = np.array([r["folds"] for r in rows])
    n = e.shape[1]
    rel = e / e.min(0)
    idx = rng.integers(0, n, size=(200, n))
    best = int(order(e, BEST_BY.get(rule, "sum"), rel)[0])
    pb = PBEST_BY.get(rule, "sum")
    if pb == "sum":
        winners = np.argmin(e[:, idx].sum(2), 0)
    else:
        winners = np.array([order(e[:, d], pb, rel[:, d])[0] for d in idx])
    p_best = np.bincount(winners, minlength=len(rows)) / 200
    worse, compared = (e > e[best]).sum(1), (e != e[best]).sum(1)
    p = np.array([binom.sf(w - 1, c, 0.5) if c else 1.0 for w, c in zip(worse, compared)])
    out = np.zeros(len(rows), dtype=bool)
    if rule == "holm":
        ranked = sorted((i for i in range(len(rows)) if i != best), key=lambda i: p[i])
        for j, i in enumerate(ranked):
            if p[i] >= ALPHA / (len(ranked) - j):
                break
            out[i] = True
    else:
        out = p < ALPHA
    out[best] = False
    inset = ~out | ((p_best >= ALPHA) if rule != "sum_nopb" else False)
    members = [i for i in range(len(rows)) if inset[i]]
    if rule in CORE:
        members = [i for i in members if i == best or worse[i] <= compared[i] / 2] or members
    elif rule in CHOICE_BY:
        centre = int(order(e, CHOICE_BY[rule], rel)[0])
        w_c, c_c = (e > e[centre]).sum(1), (e != e[centre]).sum(1)
        members = [i for i in members if i == centre or w_c[i] <= c_c[i] / 2] or members
    pick = min(members, key=lambda i: (rows[i]["n_state"], rows[i]["edf"], -p_best[i]))
    return rows[pick]["abstraction"], {rows[i]["abstraction"] for i in inset.nonzero()[0]}, len(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folds", nargs="+", type=Path)
    ap.add_argument("--tuning", type=int, default=0,
                    help="the first N sets were looked at before; the pairs with a later one "
                         "are counted apart")
    ap.add_argument("--among", default="",
                    help="comma-separated file stems: also count the pairs among these sets")
    ap.add_argument("--involving", default="",
                    help="comma-separated file stems: also count the pairs with one of these")
    ap.add_argument("--seed", type=int, default=0, help="the p_best draws' seed")
    ap.add_argument("--rules", default=",".join(RULES), help="comma-separated rules to replay")
    ap.add_argument("--show", action="store_true",
                    help="print each set's chosen space and set per segment and rule")
    args = ap.parse_args()
    tables = {f.stem: pl.read_parquet(f) for f in args.folds}
    segments = list(dict.fromkeys(next(iter(tables.values()))["segment"].to_list()))
    names = list(tables)
    among = [x for x in args.among.split(",") if x]
    involving = [x for x in args.involving.split(",") if x]
    if unknown := set(among + involving) - set(names):
        raise SystemExit(f"error: --among/--involving name no given file: {sorted(unknown)}")
    for rule in args.rules.split(","):
        if rule not in RULES:
            raise SystemExit(f"error: unknown rule {rule!r}; rules: {', '.join(RULES)}")
        rng = np.random.default_rng(args.seed)
        sets = {s: {g: decide(t.filter((pl.col("segment") == g) & pl.col("eligible")).to_dicts(),
                              rule, rng) for g in segments} for s, t in tables.items()}
        if args.show:
            for s in names:
                for g in segments:
                    chosen, members, n_el = sets[s][g]
                    print(f"  {rule} {s} {g}: {chosen}; set {len(members)}/{n_el}:"
                          f" {', '.join(sorted(members))}")
        line = []
        tuned = set(names[:args.tuning])
        every = list(itertools.permutations(names, 2))
        groups = [("all", every),
                  ("tuning", [(a, b) for a, b in every if {a, b} <= tuned]),
                  ("with a later set", [(a, b) for a, b in every if not {a, b} <= tuned])]
        if among:
            groups.append(("among " + ",".join(among),
                           [(a, b) for a, b in every if {a, b} <= set(among)]))
        if involving:
            groups.append(("with " + ",".join(involving),
                           [(a, b) for a, b in every if {a, b} & set(involving)]))
        for part, group in groups:
            pairs = [sum(sets[a][g][0] in sets[b][g][1] for g in segments) for a, b in group]
            if pairs:
                line.append(f"{part} {sum(p >= 5 for p in pairs)}/{len(pairs)}"
                            f" ({sum(pairs)}/{len(segments) * len(pairs)} segments)")
        undecided = sum(len(sets[s][g][1]) > sets[s][g][2] / 2 for s in names for g in segments)
        print(f"{rule:9s} pairs at >= 5 of {len(segments)}: {', '.join(line)};"
              f" sets holding most eligible spaces {undecided} of {len(names) * len(segments)}")


if __name__ == "__main__":
    main()

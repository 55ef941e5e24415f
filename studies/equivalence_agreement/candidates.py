"""The candidate equivalence tests on per-fold held-out errors, and the agreement they give.

    python studies/equivalence_agreement/candidates.py A.parquet B.parquet [...]

Each file is dump_folds.py's of one set of demonstrations. Per candidate test (each one-sided at
alpha 0.05 against the rank-1 space, with the best always in and every space with p_best >= 0.05
in, p_best from select's 200 draws of the folds, seed 0), the compact choice (n_state, edf,
-p_best, heldout) in each set, then for every ordered pair in how many of the six segments one
set's choice is in the other's set, and the set sizes.
"""

from __future__ import annotations

import itertools
import math
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import numpy as np
import polars as pl
from scipy import stats

from sas_pipe.model.bootstrap import draws as fold_draws
from sas_pipe.model.bootstrap import first_shares

SEGS = ["approach", "grasp", "turn", "reposition", "push", "traverse"]
ALPHA = 0.05


def load(path: str) -> dict:
    t = pl.read_parquet(path).filter(pl.col("eligible"))
    out = {}
    for seg in SEGS:
        r = t.filter(pl.col("segment") == seg)
        out[seg] = {"names": r["abstraction"].to_list(), "F": np.array(r["folds"].to_list()),
                        "H": r["heldout"].to_numpy(), "ns": r["n_state"].to_list(),
                        "edf": r["edf"].to_list()}
    return out


def decide(d: dict, test) -> tuple[list[str], str]:
    F, H = d["F"], d["H"]
    n, k = F.shape
    best = int(np.argmin(H))
    M = fold_draws(k, 200, 0)
    D = M @ F.T                       # (draws, spaces) the drawn folds' summed errors
    pbest = first_shares(list(D.T), np.ones(n, bool))
    keep = test(F, best, M, D)
    mem = [i for i in range(n) if i == best or keep[i] or pbest[i] >= ALPHA]
    pick = min(mem, key=lambda i: (d["ns"][i], d["edf"][i], -pbest[i], H[i]))
    return [d["names"][i] for i in mem], d["names"][pick]


def logr(F, b):
    return np.log(np.maximum(F, 1e-300) / np.maximum(F[b], 1e-300))


def t_sum(F, b, M, D):          # select's bootstrap of the summed fold errors (before)
    return [(D[:, i] <= D[:, b]).mean() >= ALPHA for i in range(len(F))]


def t_sign(F, b, M, D):
    return [stats.binom.sf(int((F[i] > F[b]).sum()) - 1,
                           int((F[i] != F[b]).sum()), 0.5) >= ALPHA for i in range(len(F))]


def t_wilcoxon(F, b, M, D):     # on the log ratios
    X = logr(F, b)
    return [i == b or stats.wilcoxon(X[i], alternative="greater").pvalue >= ALPHA
            for i in range(len(F))]


def t_gm_boot(F, b, M, D):      # bootstrap of the mean log ratio over the folds
    G = M @ logr(F, b).T
    return [(G[:, i] <= 0).mean() >= ALPHA for i in range(len(F))]


def t_gm_t(F, b, M, D):         # one-sided t test on the log ratios
    X = logr(F, b)
    k = X.shape[1]
    out = []
    for i in range(len(F)):
        m, s = X[i].mean(), X[i].std(ddof=1)
        p = (stats.t.sf(m / (s / math.sqrt(k)), k - 1) if s > 0
             else (1.0 if m <= 0 else 0.0))
        out.append(i == b or p >= ALPHA)
    return out


def _resampled(F, b, stat):
    X = logr(F, b)
    idx = np.random.default_rng(0).integers(0, X.shape[1], size=(200, X.shape[1]))
    return [(stat(X[i][idx]) <= 0).mean() >= ALPHA for i in range(len(F))]


def t_median_boot(F, b, M, D):
    return _resampled(F, b, lambda x: np.median(x, axis=1))


def t_trim_boot(F, b, M, D):
    return _resampled(F, b, lambda x: stats.trim_mean(x, 0.1, axis=1))


TESTS = {"sum": t_sum, "sign": t_sign, "wilcoxon": t_wilcoxon, "gm_boot": t_gm_boot, "gm_t": t_gm_t,
             "median_boot": t_median_boot, "trim_boot": t_trim_boot}


def main() -> None:
    files = sys.argv[1:]
    sets = {f: load(f) for f in files}
    for name, test in TESTS.items():
        dec = {f: {s: decide(sets[f][s], test) for s in SEGS} for f in files}
        pairs = [sum(dec[a][s][1] in dec[b][s][0] for s in SEGS)
                 for a, b in itertools.permutations(files, 2)]
        sizes = [[len(dec[f][s][0]) for s in SEGS] for f in files]
        print(f"{name:12s} pairs {pairs}  sizes {sizes}")


if __name__ == "__main__":
    main()

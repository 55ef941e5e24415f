"""Why the fits over the supported basis functions are still rank-deficient.

For every eligible (segment, abstraction) of RUN's selection: the functions some sample reaches
(the fit's support, `--basis-support data`), the rank of A over them, and how much of the
missing rank lies within a single state variable (that variable's kept RBFs and the constant
are collinear), split by how many distinct values the variable takes in the segment.
`--rho 1` repeats it with unweighted samples (is it the rho weighting?).

    python studies/basis_support/run.py RUN [--rho 0.95]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import numpy as np
import polars as pl

from sas_pipe.artifacts.features import feature_tables
from sas_pipe.engine import EngineConfig
from sas_pipe.fitting.mapreduce import build_plan, reduce_demos
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.stats import RANK_RTOL, supported


def rank(M: np.ndarray) -> int:
    """The numerical rank select reports (eigenvalues above RANK_RTOL of the largest)."""
    ev = np.linalg.eigvalsh(M)
    return int((ev > RANK_RTOL * ev[-1]).sum()) if len(ev) and ev[-1] > 0 else 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--rho", type=float, default=0.95)
    args = ap.parse_args()
    paths = feature_tables(args.run, None)
    cfg = SelectConfig(rho=args.rho)
    plan = build_plan(paths, cfg)
    red = reduce_demos(paths, plan, cfg, EngineConfig(workers=1, progress=False))
    sel = pl.read_parquet(args.run / "selection" / "selection.parquet").filter(
        pl.col("eligible"))
    rows = pl.concat([pl.read_parquet(p) for p in paths], how="diagonal_relaxed")
    by_name = {a.name: a for a in plan.abstractions}
    kept, ranks, declared = [], [], []
    within = {"1 value": [0, 0], "2-10 values": [0, 0], ">10 values": [0, 0]}
    for r in sel.iter_rows(named=True):
        key = (r["segment"], r["abstraction"])
        A = sum(f[key].A for f in red.folds if key in f)
        basis = by_name[r["abstraction"]].basis
        keep = supported(A)
        kept.append(len(keep))
        ranks.append(rank(A[np.ix_(keep, keep)]))
        declared.append(basis.n_basis)
        seg = rows.filter(pl.col("segment") == r["segment"])
        d = np.diagonal(A)
        last = basis.n_basis - 1
        offsets = [0, *np.cumsum(basis.n_per_var)] if basis.kind == "rbf" else None
        for v, col in enumerate(basis.columns if offsets else ()):
            idx = [i for i in range(offsets[v], offsets[v + 1]) if d[i] > 0]
            if not idx:
                continue
            J = [*idx, last]
            n_values = seg[col].drop_nulls().n_unique()
            bucket = ("1 value" if n_values <= 1 else "2-10 values" if n_values <= 10
                      else ">10 values")
            within[bucket][0] += 1
            within[bucket][1] += len(J) - rank(A[np.ix_(J, J)])
    kept, ranks, declared = map(np.array, (kept, ranks, declared))
    print(f"{len(kept)} eligible fits (rho {args.rho}): singular over every function "
          f"{int((ranks < declared).sum())}, over the supported ones {int((ranks < kept).sum())}")
    print(f"kept functions: min {kept.min()}, median {np.median(kept):g}, max {kept.max()} "
          f"of {declared.min()}-{declared.max()}")
    q = np.percentile(ranks / kept, [0, 25, 50, 75, 100])
    print("rank_A / n_kept quartiles: " + " ".join(f"{x:.3f}" for x in q))
    print(f"missing rank: {int((kept - ranks).sum())}, of it within one variable's functions:")
    for bucket, (n, miss) in within.items():
        print(f"  variables with {bucket:<11} in the segment: {n:4d} variables, {miss:4d}")


if __name__ == "__main__":
    main()

"""Dump every (segment, abstraction)'s held-out value error per fold (select's internals).

    python studies/equivalence_agreement/dump_folds.py RUN K OUT.parquet

K: heldout_folds. Reads RUN's feature tables, fits as select does (no trends, no learning
curve) and writes one row per fitted (segment, abstraction): eligible, n_state, edf, heldout
and `folds`, the K held-out errors (FitResult.fold_errors), which candidates.py compares.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder


def main() -> None:
    import polars as pl
    from threadpoolctl import threadpool_limits

    from sas_pipe.artifacts.features import feature_tables
    from sas_pipe.batch import Batch
    from sas_pipe.engine import Engine, EngineConfig, run_tasks
    from sas_pipe.fitting.mapreduce import build_plan, fit_group_task, reduce_demos
    from sas_pipe.select import stage
    from sas_pipe.select.config import SelectConfig

    run, k, out = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    cfg = SelectConfig(heldout_folds=k, trends=False, learning_curve=False)
    with Engine(EngineConfig(progress=False, workers=2), stage.worker_memory_mb(cfg)) as pool:
        paths = stage.screen_tables(run, feature_tables(run, None), Batch("select"), cfg)
        plan = build_plan(paths, cfg)
        red = reduce_demos(paths, plan, cfg, pool)
        with threadpool_limits(limits=1, user_api="blas"):
            solves = stage.plan_solves(red, plan, cfg, [red.n_folds])
            res = [[o] if not o.ok else o.result
                   for o in run_tasks(fit_group_task, solves.jobs, pool, "fitting")]
    rows = []
    for _, seg, seg_rows, results in solves.solved(res):
        for a, r, fit in zip(plan.abstractions, seg_rows, results):
            if fit is None or fit.fold_errors is None:
                continue
            rows.append({"segment": seg, "abstraction": a.name, "eligible": r["eligible"],
                         "n_state": r["n_state"], "edf": fit.row["edf_value"],
                         "heldout": fit.row["heldout"], "folds": list(fit.fold_errors)})
    pl.DataFrame(rows).write_parquet(out)
    print(f"{out}: {len(rows)} fits, {red.n_folds} folds")


if __name__ == "__main__":
    main()

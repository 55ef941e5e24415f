"""Memory does not grow with the number of demonstrations (the reduce keeps no per-demo data).

Peak traced allocations (numpy reports to tracemalloc) of the map-reduce, the solves and the
trend pass on 10 and on 50 synthetic demonstrations with a 101-function basis (4 abstractions x
2 segments): were per-demonstration statistics kept, the larger run would hold ~0.65 MB more
per extra demonstration (~26 MB, against a limit of 15 % + 4 MB).
The benchmark (`python benchmarks/select.py --memory`) shows the same at 10 vs 1000, in RSS.
"""

from __future__ import annotations

import tracemalloc

from sas_pipe.artifacts.features import feature_tables
from sas_pipe.engine import EngineConfig
from sas_pipe.model.config import SelectConfig
from sas_pipe.select.stage import build_plan, compute_trends, reduce_demos, summarise
from sas_pipe.testing.synthetic import SyntheticSpec, write_run


def _peak(run, lib) -> int:
    # both runs at 10 folds (the default, 20, would give the 10-demonstration run 10 and the
    # other 20): the reduce keeps one accumulator a fold, so memory is flat beyond them
    cfg = SelectConfig(abstractions=lib, n_rbf=100, heldout_folds=10)
    eng = EngineConfig(progress=False)
    paths = feature_tables(run)
    plan = build_plan(paths, cfg)
    tracemalloc.start()
    try:
        red = reduce_demos(paths, plan, cfg, eng)
        summarise(red, plan, cfg)
        compute_trends(paths, plan, red, cfg, eng)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_peak_memory_flat_in_demonstrations(tmp_path):
    spec = SyntheticSpec(min_len=6, max_len=10)
    small = _peak(tmp_path / "a", write_run(tmp_path / "a", spec, 10, seed=2))
    large = _peak(tmp_path / "b", write_run(tmp_path / "b", spec, 50, seed=2))
    print(f"peak traced memory: 10 demos {small / 1e6:.1f} MB, 50 demos {large / 1e6:.1f} MB")
    assert large < 1.15 * small + 4e6, (small, large)

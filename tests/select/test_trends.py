"""The error after every step equals a fit recomputed from scratch on each prefix."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from sas_pipe.artifacts.features import feature_tables, to_array
from sas_pipe.constants import REWARD_COLUMN
from sas_pipe.engine import EngineConfig
from sas_pipe.fitting.demo import load_demo
from sas_pipe.fitting.trends import TrendAccumulator, decayed_cumsum
from sas_pipe.model.basis import Basis
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.stats import Stats, batch_stats, segment_rewards, solve
from sas_pipe.select.stage import build_plan, compute_trends, reduce_demos


def segment_arrays(df: pl.DataFrame, segment: str, reward: str) -> tuple[pl.DataFrame,
                                                                          np.ndarray]:
    """The segment's rows in step order and their rewards (T,), read with polars here, apart
    from the trend task's own row extraction (select.demo.DemoArrays)."""
    rows = df.filter(pl.col("segment") == segment)
    if reward == "column":
        return rows, rows[REWARD_COLUMN].cast(pl.Float64).to_numpy().astype(np.float64)
    return rows, segment_rewards(rows.height)


def test_decayed_cumsum_matches_loop(rng):
    X = rng.normal(size=(300, 3))
    Y = decayed_cumsum(X, 0.9)
    want = np.zeros(3)
    for k in range(300):
        want = 0.9 * want + X[k]
        np.testing.assert_allclose(Y[k], want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("basis,reward", [("rbf", "segments"), ("linear", "segments"),
                                          ("rbf", "column")])
def test_trend_equals_prefix_refit(synthetic_run, basis, reward):
    run, lib, spec = synthetic_run
    if reward == "column":   # a reward of the table's own: differs between demonstrations
        for path in sorted((run / "features").glob("*.parquet")):
            meta = pl.read_parquet_metadata(path)
            df = pl.read_parquet(path).with_columns(
                reward=(pl.col("m.drive.speed") * 7.0 - 1.0))
            df.write_parquet(path, metadata={k: v for k, v in meta.items() if k != "ARROW:schema"})
    cfg = SelectConfig(abstractions=lib, basis=basis, n_rbf=12, reward=reward)
    eng = EngineConfig(progress=False)
    paths = feature_tables(run)
    plan = build_plan(paths, cfg)
    red = reduce_demos(paths, plan, cfg, eng)
    trends = compute_trends(paths, plan, red, cfg, eng)
    demos = [load_demo(p, plan)[1] for p in paths]
    for segment in spec.segments:
        per_demo = [segment_arrays(df, segment, plan.reward) for df in demos]
        lengths = [rows.height for rows, _ in per_demo]
        assert len(set(lengths)) > 1          # demonstrations of different lengths
        for a in plan.abstractions[:2]:
            got = trends.filter((pl.col("segment") == segment)
                                & (pl.col("abstraction") == a.name)).sort("step")
            assert got.height == max(lengths)
            for k in range(max(lengths)):
                total = Stats.zeros(a.basis.n_basis, len(a.motor_columns))
                for rows, r in per_demo:
                    # aligned at the end: a demo's samples up to step k
                    n = rows.height - (max(lengths) - 1 - k)
                    if n <= 0:
                        continue
                    pre = rows.head(n)
                    cols, vals = a.basis.band(to_array(pre, list(a.basis.columns)))
                    total.add(batch_stats(cols, vals, a.basis.n_basis,
                                          to_array(pre, list(a.motor_columns)), r[:n], cfg.rho))
                want = solve(total, cfg.ridge).e_value
                err = got["error"][k]
                assert abs(err - want) <= 1e-8 * max(abs(want), total.q), (segment, a.name, k)
                assert got["n_samples"][k] == total.n


def test_trends_over_the_live_functions_equal_the_full_basis(rng):
    """Restricted to the functions some sample reaches (what select passes), the trend is the
    full basis' (whose dead functions have zero rows and weights)."""
    cols3 = ["s.x.a", "s.x.b", "s.x.c"]
    basis = Basis.rbf(cols3, {c: (0.0, 1.0) for c in cols3}, n_rbf=30)
    demos = []
    for _ in range(4):
        T = int(rng.integers(6, 20))
        cols, vals = basis.band(rng.uniform(0.2, 0.6, size=(T, 3)))
        demos.append((cols, vals, rng.normal(size=T)))
    t_max = max(len(c) for c, _, _ in demos)
    p = basis.n_basis
    diag = np.zeros(p, dtype=bool)
    for cols, vals, _ in demos:
        diag[cols[vals != 0]] = True
    live = np.flatnonzero(diag)
    assert len(live) < p
    full, compact = TrendAccumulator(t_max, p), TrendAccumulator(t_max, p, live=live)
    for cols, vals, r in demos:
        full.add_demo(cols, vals, r, 0.9)
        compact.add_demo(cols, vals, r, 0.9)
    np.testing.assert_allclose(compact.errors(0.9, 1e-6), full.errors(0.9, 1e-6), rtol=1e-9)
    # a feature outside the functions it was told of is an error, not a silent drop
    narrow = TrendAccumulator(t_max, p, live=live[1:])
    with pytest.raises(ValueError, match="live"):
        for cols, vals, r in demos:
            narrow.add_demo(cols, vals, r, 0.9)


def test_trends_do_not_depend_on_how_tasks_are_packed(synthetic_run):
    """One part per abstraction and task (a tiny memory budget) or every part in one task:
    the same trends, bit for bit, in the same order (each abstraction has its accumulator)."""
    run, lib, _ = synthetic_run
    eng = EngineConfig(progress=False)
    paths = feature_tables(run)
    tables = []
    for mb in (1e-6, 1024.0):
        cfg = SelectConfig(abstractions=lib, n_rbf=12, trend_memory_mb=mb)
        plan = build_plan(paths, cfg)
        red = reduce_demos(paths, plan, cfg, eng)
        tables.append(compute_trends(paths, plan, red, cfg, eng))
    assert tables[0].height > 0 and tables[0].equals(tables[1])


@pytest.mark.parametrize("common", [False, True])
def test_chunked_steps_give_the_bits_of_the_step_sums(rng, common):
    """With one batch of visits (up to DEMO_BATCH) the steps are summed and solved a chunk at
    a time; summed first into Inc_A (what more visits need), the same products and sums give
    the same errors, bit for bit, and a pass with more visits than a batch agrees closely."""
    from sas_pipe.fitting import trends as T

    cols_ = ["s.x", "s.y"]
    basis = Basis.rbf(cols_, {c: (0.0, 1.0) for c in cols_}, 16)
    p = basis.n_basis
    t_max = 40
    demos = []
    for _ in range(7):
        n = int(rng.integers(5, t_max + 1))
        X = np.clip(rng.uniform(0.2, 0.8, 2) + np.cumsum(rng.normal(0, 0.03, (n, 2)), axis=0),
                    0, 1)
        cols, vals = basis.band(X)
        demos.append((cols, vals, segment_rewards(n) if common else rng.normal(size=n)))
    t_max = max(len(c) for c, _, _ in demos)
    rewards = segment_rewards(t_max) if common else None
    chunked, summed = TrendAccumulator(t_max, p, rewards), TrendAccumulator(t_max, p, rewards)
    for cols, vals, r in demos:
        chunked.add_demo(cols, vals, r, 0.9)
        summed.add_demo(cols, vals, r, 0.9)
    summed.flush()                      # Inc_A made, as after a full batch
    assert chunked.inc_A is None and summed.inc_A is not None
    got, want = chunked.errors(0.9, 1e-6), summed.errors(0.9, 1e-6)
    assert chunked.inc_A is None        # never made: STEP_CHUNK steps at a time
    assert np.array_equal(got.view(np.int64), want.view(np.int64))
    small = TrendAccumulator(t_max, p, rewards)
    old, T.DEMO_BATCH = T.DEMO_BATCH, 3  # several batches
    try:
        for cols, vals, r in demos:
            small.add_demo(cols, vals, r, 0.9)
    finally:
        T.DEMO_BATCH = old
    np.testing.assert_allclose(small.errors(0.9, 1e-6), want, rtol=1e-9)


@pytest.mark.parametrize("ridge", [1e-6, 0.0])    # 0: singular steps take the fallback
def test_errors_leave_the_step_sums_as_the_recursion_makes_them(rng, ridge):
    """errors() solves each step with its ridge on the diagonal, added in place and taken off
    again: Inc_A ends as the sums S_k = rho S_{k-1} + Inc_k, bit for bit, the ridge nowhere."""
    cols_ = ["s.x", "s.y"]
    basis = Basis.rbf(cols_, {c: (0.0, 1.0) for c in cols_}, 16)
    acc, ref = TrendAccumulator(30, basis.n_basis), TrendAccumulator(30, basis.n_basis)
    for _ in range(2):
        n = int(rng.integers(10, 31))
        cols, vals = basis.band(rng.uniform(0.3, 0.5, size=(n, 2)))
        r = rng.normal(size=n)
        acc.add_demo(cols, vals, r, 0.9)
        ref.add_demo(cols, vals, r, 0.9)
    acc.flush()
    ref.flush()
    want = np.concatenate([S.copy() for _, S in ref._steps(0.9)])   # the recursion alone
    errors = acc.errors(0.9, ridge)
    assert np.isfinite(errors).all()
    assert np.array_equal(acc.inc_A.view(np.int64), want.view(np.int64))

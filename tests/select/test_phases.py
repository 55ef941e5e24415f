"""select --segments phases: the tables' phase labels as the segments, a re-entered phase as
its visits (each with its own end reward; returns do not run on into the next visit)."""

from __future__ import annotations

import dataclasses

import numpy as np
import polars as pl
import pytest

from sas_pipe.artifacts.selection import load_trends
from sas_pipe.engine import EngineConfig
from sas_pipe.errors import SasPipeError
from sas_pipe.fitting.demo import DemoItem, demo_task, phase_level, visits
from sas_pipe.fitting.mapreduce import build_plan
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.stats import batch_stats, segment_rewards
from sas_pipe.select.stage import select
from sas_pipe.testing.synthetic import SyntheticSpec, synthetic_demo, write_demo

ENG = EngineConfig(progress=False, workers=1)


def test_visits_are_the_runs_of_a_label():
    labels = np.array(["a", "a", "b", "a", "a", "a", "c", "a"])
    assert [v.tolist() for v in visits(labels, "a")] == [[0, 1], [3, 4, 5], [7]]
    assert [v.tolist() for v in visits(labels, "c")] == [[6]]
    assert visits(labels, "z") == []


def _run(tmp_path, n, relabel):
    spec = SyntheticSpec()
    for k in range(n):
        df = synthetic_demo(spec, f"demo_{k:04d}", 11 + k)
        df = relabel(df).with_columns(pl.col("phase_index").cast(pl.Int32))
        write_demo(df, tmp_path / "run" / "features" / f"demo_{k:04d}.parquet", spec.ranges())
    lib = tmp_path / "run" / "library.toml"
    lib.write_text(spec.library_toml())
    return spec, lib


def _same_as_segments(df):
    return df.with_columns(phase=pl.col("segment"), phase_index=pl.col("segment_index"))


def test_phases_equal_to_the_segments_give_the_recorded_selection(tmp_path):
    _, lib = _run(tmp_path, 6, _same_as_segments)
    cfg = {"abstractions": lib, "trends": True, "bootstrap_draws": 30}
    rec = select(tmp_path / "run", SelectConfig(**cfg), ENG).selection
    rec_trends = load_trends(tmp_path / "run")
    ph = select(tmp_path / "run", SelectConfig(segments="phases", **cfg), ENG, force=True)
    assert ph.selection.drop("flags").equals(rec.drop("flags"))
    assert load_trends(tmp_path / "run").equals(rec_trends)


def _reentered(df):
    """Segment one's first half is phase p, its second half q; the last 15 rows of segment
    two are p again (a second visit)."""
    n1 = df.filter(pl.col("segment") == "one").height
    idx = pl.int_range(0, pl.len())
    n = df.height
    phase = (pl.when(idx < n1 // 2).then(pl.lit("p")).when(idx < n1).then(pl.lit("q"))
             .when(idx >= n - 15).then(pl.lit("p")).otherwise(pl.lit("r")))
    return df.sort("step").with_columns(phase=phase).with_columns(
        phase_index=pl.col("phase").replace_strict({"p": 0, "q": 1, "r": 2}))


def test_a_reentered_phase_sums_its_visits_each_with_its_own_returns(tmp_path):
    _, lib = _run(tmp_path, 1, _reentered)
    path = tmp_path / "run" / "features" / "demo_0000.parquet"
    cfg = SelectConfig(abstractions=lib, segments="phases")
    plan = dataclasses.replace(build_plan([path], cfg), phases=phase_level([path]))
    out = demo_task(DemoItem(path, plan))
    df = _reentered(pl.read_parquet(path)).sort("step")
    a = plan.abstractions[0]
    runs = visits(df["phase"].to_numpy(), "p")
    assert len(runs) == 2
    want = None
    for idx in runs:
        X = df[idx.tolist()].select(a.basis.columns).to_numpy().astype(np.float64)
        cols, vals = a.basis.band(X)
        m = df[idx.tolist()].select(a.motor_columns).to_numpy().astype(np.float64)
        s = batch_stats(cols, vals, a.basis.n_basis, m, segment_rewards(len(idx)), plan.rho,
                        "dense", plan.policy_weighting, None)
        if want is None:
            want = s
        else:
            s.n_demos = 0
            want.add(s)
    got = out.stats[("p", a.name)]
    np.testing.assert_allclose(got.A, want.A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got.b, want.b, rtol=1e-12, atol=1e-9)
    assert got.q == pytest.approx(want.q, rel=1e-12) and got.n_demos == 1
    assert out.lengths["p"] == max(len(i) for i in runs)
    # one run over both visits would carry the second visit's rewards into the first's returns
    both = np.concatenate(runs)
    X = df[both.tolist()].select(a.basis.columns).to_numpy().astype(np.float64)
    cols, vals = a.basis.band(X)
    m = df[both.tolist()].select(a.motor_columns).to_numpy().astype(np.float64)
    r = np.concatenate([segment_rewards(len(i)) for i in runs])
    joined = batch_stats(cols, vals, a.basis.n_basis, m, r, plan.rho, "dense",
                         plan.policy_weighting, None)
    assert not np.allclose(joined.b, got.b)


def test_tables_without_phase_labels_are_refused_in_one_line(tmp_path):
    spec = SyntheticSpec()
    for k in range(2):
        write_demo(synthetic_demo(spec, f"demo_{k:04d}", k),
                   tmp_path / "run" / "features" / f"demo_{k:04d}.parquet", spec.ranges())
    lib = tmp_path / "run" / "library.toml"
    lib.write_text(spec.library_toml())
    with pytest.raises(SasPipeError, match="has no phase labels"):
        select(tmp_path / "run", SelectConfig(abstractions=lib, segments="phases"), ENG)
    assert not (tmp_path / "run" / "selection").exists()


def test_evaluate_and_report_refuse_a_selection_on_the_phases(tmp_path):
    from sas_pipe.artifacts.segments import check_selection_segments
    from sas_pipe.errors import RunDirError

    summary = {"config": {"segments": "phases"}}
    for asked in ("recorded", "auto"):
        with pytest.raises(RunDirError, match="made on the demonstrator's phases"):
            check_selection_segments(tmp_path, asked, summary)

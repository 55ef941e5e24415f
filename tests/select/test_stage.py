"""The stage end to end on synthetic tables: what is chosen, determinism, the outputs."""

from __future__ import annotations

import json

import numpy as np
import polars as pl
import pytest

from sas_pipe.artifacts import selection as O
from sas_pipe.constants import RANGES_METADATA_KEY
from sas_pipe.engine import EngineConfig
from sas_pipe.model.config import SelectConfig
from sas_pipe.select.stage import select
from sas_pipe.testing.synthetic import SyntheticSpec, synthetic_demo, write_demo, write_run

ENG = EngineConfig(progress=False)


@pytest.mark.parametrize("signal", ["sig", "noise_b"])
@pytest.mark.parametrize("basis", ["rbf", "linear"])
def test_informative_abstraction_is_chosen_under_every_criterion(tmp_path, signal, basis):
    # The group that tracks the steps left is the signal; which one it is varies, so nothing
    # but the data can decide.
    spec = SyntheticSpec(signal=signal)
    # 12: at 8 the noise space `sig` is at most the signal's held-out error in 7% of the
    # resamples (some folds left out make the signal's fit extrapolate badly): equivalent
    lib = write_run(tmp_path / "run", spec, 12, seed=3)
    for criterion in ("paper", "bic", "heldout"):
        res = select(tmp_path / "run", SelectConfig(abstractions=lib, basis=basis,
                                                    criterion=criterion, trends=False), ENG)
        sel = res.selection
        best = sel.filter(pl.col("rank") == 1)
        assert best["abstraction"].to_list() == [signal] * 2, (criterion, best)
        assert (best["margin"] > 0).all()
        # the signal is always in the set; held-out error, the default, also selects it (the
        # in-sample criteria can leave a noise space within the resamples' 5%)
        assert best["equivalent"].all()
        if criterion == "heldout":
            assert res.chosen == {s: signal for s in spec.segments}, (criterion, sel)


def test_outputs_round_trip_and_agree(synthetic_run):
    run, lib, spec = synthetic_run
    res = select(run, SelectConfig(abstractions=lib, n_rbf=40), ENG)
    sel = O.load_selection(run)
    assert sel.equals(res.selection)
    for col in ("segment", "abstraction", "motor", "n_basis", "n_demos", "n_samples", "e_value",
                "e_policy", "eligible", "rank", "selected"):
        assert col in sel.columns
    assert O.chosen(run) == res.chosen
    # the inactive motor program is not eligible; everything else is
    hold = sel.filter(pl.col("motor") == spec.inactive_motor)
    assert not hold["eligible"].any() and hold["rank"].is_null().all()
    assert "inactive_motor" in hold["flags"][0]
    # trends: the last step of every curve equals the final e_value
    tr = O.load_trends(run)
    last = tr.group_by("segment", "abstraction").agg(pl.col("error").sort_by("step").last())
    joined = sel.join(last, on=["segment", "abstraction"])
    np.testing.assert_allclose(joined["error"], joined["e_value"], rtol=1e-9)
    # fits evaluate V and pi on samples: consistent with the errors stored
    fits = O.load_fits(run)
    assert len(fits) == sel.height
    df = pl.read_parquet(min((run / "features").glob("*.parquet")))
    seg = df.filter(pl.col("segment") == spec.segments[0])
    fit = fits[(spec.segments[0], spec.signal)]
    v, pi = fit.value(seg), fit.policy(seg)
    assert v.shape == (seg.height,) and pi.shape == (seg.height, 2)
    returns = 1000.0 - (seg.height - np.arange(seg.height))        # -1 a step, +1000 at end
    assert np.abs(v - returns).mean() < 5.0                          # the signal predicts it
    speed = seg[fit.motor_columns[0]].to_numpy()
    assert np.abs(pi[:, 0] - speed).mean() < 0.1
    summary = O.load_summary(run)
    assert summary["n_demos"] == 6 and summary["criterion"] == "heldout"


def _frames_close(a: pl.DataFrame, b: pl.DataFrame) -> None:
    assert a.columns == b.columns and a.height == b.height
    for c in a.columns:
        if a[c].dtype == pl.Float64:
            x, y = a[c].to_numpy(), b[c].to_numpy()
            ok = np.isnan(x) == np.isnan(y)
            assert ok.all(), c
            np.testing.assert_allclose(x[~np.isnan(x)], y[~np.isnan(y)], rtol=1e-12, atol=0)
        else:
            assert a[c].to_list() == b[c].to_list(), c


def _engines_run(tmp_path):
    spec = SyntheticSpec(min_len=10, max_len=16)
    lib = write_run(tmp_path / "run", spec, 7, seed=5)
    cfg = SelectConfig(abstractions=lib, n_rbf=30)
    one = select(tmp_path / "run", cfg, ENG).selection
    return cfg, one, O.load_trends(tmp_path / "run")


def test_one_and_two_workers_agree(tmp_path):
    cfg, one, t1 = _engines_run(tmp_path)
    two = select(tmp_path / "run", cfg, EngineConfig(workers=2, progress=False),
                 force=True).selection
    _frames_close(one, two)
    _frames_close(t1, O.load_trends(tmp_path / "run"))


@pytest.mark.slow   # starts Ray
def test_ray_agrees_with_one_worker(tmp_path):
    pytest.importorskip("ray")
    cfg, one, t1 = _engines_run(tmp_path)
    ray = select(tmp_path / "run", cfg, EngineConfig(workers=2, engine="ray", progress=False),
                 force=True).selection
    _frames_close(one, ray)
    _frames_close(t1, O.load_trends(tmp_path / "run"))


def test_short_segment_flagged_singular_and_missing_segment_reported_empty(tmp_path):
    spec = SyntheticSpec(segments=("approach", "grasp", "turn"))
    feats = tmp_path / "run" / "features"
    for k in range(3):
        # grasp has 4 samples in each demo: far fewer than the 201 functions of the basis
        df = synthetic_demo(spec, f"d{k}", k, lengths={"approach": 30, "grasp": 4, "turn": 0})
        write_demo(df, feats / f"d{k}.parquet", spec.ranges())
    lib = tmp_path / "lib.toml"
    lib.write_text(spec.library_toml())
    res = select(tmp_path / "run", SelectConfig(abstractions=lib), ENG)
    sel = res.selection
    grasp = sel.filter(pl.col("segment") == "grasp")
    assert grasp["singular"].all() and (grasp["rank_A"] <= 12).all()
    assert grasp["flags"].str.contains("singular").all()
    assert grasp["e_value"].is_finite().all()
    # turn is a standard segment none of the demonstrations has: reported, empty, not chosen
    turn = sel.filter(pl.col("segment") == "turn")
    assert turn.height == 4 and (turn["n_samples"] == 0).all() and not turn["eligible"].any()
    assert turn["flags"].str.contains("empty").all()
    assert res.chosen["turn"] is None
    assert set(res.chosen) == {"approach", "grasp", "turn", "reposition", "push", "traverse"}


def test_reward_column(tmp_path):
    spec = SyntheticSpec()
    feats = tmp_path / "run" / "features"
    for k in range(4):
        df = synthetic_demo(spec, f"d{k}", k)
        # a reward the noise_a group explains: its first variable, nulls as 0
        df = df.with_columns(reward=pl.col("s.noise_a.v1") * 10.0)
        write_demo(df, feats / f"d{k}.parquet", spec.ranges())
    lib = tmp_path / "lib.toml"
    lib.write_text(spec.library_toml())
    a = select(tmp_path / "run", SelectConfig(abstractions=lib, reward="column", basis="linear",
                                              trends=False), ENG)
    b = select(tmp_path / "run", SelectConfig(abstractions=lib, basis="linear", trends=False),
               ENG)
    assert not np.allclose(a.selection["e_value"].to_numpy(), b.selection["e_value"].to_numpy())
    meta = json.loads(pl.read_parquet_metadata(feats / "d0.parquet")[RANGES_METADATA_KEY])
    assert "s.noise_a.v1" in meta


def _snapshot(run) -> dict:
    """Every file of the selection and the manifest: its bytes and modification time."""
    files = [*sorted((run / "selection").iterdir()), run / "manifest.json"]
    return {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in files}


def _rewrite(table) -> None:
    """The same rows and metadata in other bytes (another compression): a changed input."""
    import pyarrow.parquet as pq

    data = pq.read_table(table)
    meta = {**(data.schema.metadata or {}), **(pq.read_metadata(table).metadata or {})}
    pq.write_table(data.replace_schema_metadata(meta), table, compression="gzip")


def test_a_rerun_with_nothing_changed_is_up_to_date_and_writes_nothing(synthetic_run):
    run, lib, _ = synthetic_run
    cfg = SelectConfig(abstractions=lib, n_rbf=20)
    first = select(run, cfg, ENG)
    assert not first.up_to_date
    before = _snapshot(run)
    again = select(run, cfg, ENG)
    assert again.up_to_date
    assert again.chosen == first.chosen and again.criterion == first.criterion
    assert again.n_demos == first.n_demos and again.selection.equals(first.selection)
    assert _snapshot(run) == before            # byte-identical, mtimes unchanged
    forced = select(run, cfg, ENG, force=True)
    assert not forced.up_to_date and forced.selection.equals(first.selection)
    after = _snapshot(run)
    assert after[O.SUMMARY_FILE][1] != before[O.SUMMARY_FILE][1]   # written again


def test_a_changed_table_config_or_code_is_selected_again(synthetic_run, monkeypatch):
    from sas_pipe.select import stage

    run, lib, _ = synthetic_run
    cfg = SelectConfig(abstractions=lib, n_rbf=20, trends=False)
    select(run, cfg, ENG)
    assert select(run, cfg, ENG).up_to_date
    other = cfg.replace(n_rbf=24)
    assert not select(run, other, ENG).up_to_date           # the config
    assert not select(run, cfg, ENG).up_to_date             # back to the first config
    _rewrite(min((run / "features").glob("*.parquet")))
    res = select(run, cfg, ENG)                              # a table's bytes
    assert not res.up_to_date
    assert select(run, cfg, ENG).up_to_date
    monkeypatch.setattr(stage, "code_digest", lambda: "another version of the code")
    assert not select(run, cfg, ENG).up_to_date              # the code
    assert select(run, cfg, ENG).up_to_date


def test_the_code_digest_covers_the_fit_it_runs():
    from pathlib import Path

    from sas_pipe.digests import source_closure
    from sas_pipe.select import stage

    closure = {p.relative_to(Path(stage.__file__).parents[1]).as_posix()
               for p in source_closure([Path(stage.__file__)])}
    for module in ("select/stage.py", "fitting/mapreduce.py", "fitting/trends.py",
                   "model/stats.py", "model/basis.py", "model/bootstrap.py",
                   "artifacts/selection.py"):
        assert module in closure, module

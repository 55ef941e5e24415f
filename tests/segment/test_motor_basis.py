"""The motor levels' own linear regression on the state (motor_basis "linear"), the tempered
return (return_weight) and the motor constant's prior: known answers on small tables."""

import json

import numpy as np
import polars as pl
import pytest

from sas_pipe.errors import ConfigError
from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.direct import stretch_evidence
from sas_pipe.segment.evidence import RegressionPrior, direct_log_evidence
from sas_pipe.segment.tables import build_plan, load_demo, returns
from sas_pipe.segment.viterbi import segment_demo
from tests.segment.synth import RANGES, planted_table, write_library, write_table

LINEAR = {"motor_basis": "linear", "return_weight": 0.0, "motor_constant_precision": 1e-4}


def loaded(tmp_path, df, **kw):
    path = write_table(df, tmp_path / "features" / "demo-000000.parquet")
    cfg = SegmentConfig(abstractions=write_library(tmp_path), **kw)
    d = load_demo(path, build_plan(path, cfg), cfg)
    return d, returns(d.reward), cfg


def search(d, R, cfg):
    return segment_demo(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own,
                        d.program, motor_design=d.motor_design)


def mean_shift_table(T=160, at=80, shift=0.2, noise=0.01, seed=0):
    """One abstraction (A) drives all along: m.nav.speed = c + 0.5 (x - 0.5) with x = s.a.x
    moving back and forth; c jumps by `shift` at step `at`, nothing else changes."""
    rng = np.random.default_rng(seed)
    t = np.arange(T)
    x = 0.5 + 0.3 * np.sin(2 * np.pi * t / 50)
    c = np.where(t < at, 0.2, 0.2 + shift)
    speed = c + 0.5 * (x - 0.5) + noise * rng.standard_normal(T)
    q0 = noise * rng.standard_normal(T)
    return pl.DataFrame({
        "demo_id": ["demo-000000"] * T, "step": t.astype(np.int64), "t": t * 0.05,
        "segment": ["s"] * T, "segment_index": np.zeros(T, dtype=np.int32),
        "s.a.x": x, "s.b.x": np.full(T, 0.3), "m.nav.speed": speed, "m.arm.q0": q0,
        "a.nav.speed": np.append(np.diff(speed), 0.0), "a.arm.q0": np.append(np.diff(q0), 0.0)})


def test_the_linear_design_is_the_state_scaled_by_its_range_and_a_constant(tmp_path):
    df = planted_table([30, 30], "AB")
    d, _, _ = loaded(tmp_path, df, motor_basis="linear", motor_constant_precision=1e-3)
    lo, hi = RANGES["s.a.x"]
    want = (df["s.a.x"].to_numpy() - lo) / (hi - lo) - 0.5
    assert d.motor_features.shape == (2, 60, 2)
    np.testing.assert_allclose(d.motor_features[0, :, 0], want)
    np.testing.assert_array_equal(d.motor_features[:, :, 1], 1.0)
    np.testing.assert_allclose(d.motor_precisions, [[1e-4, 1e-3], [1e-4, 1e-3]])
    assert loaded(tmp_path, df, motor_basis="rbf")[0].motor_design is None   # the return's


def test_the_searchs_evidence_is_the_closed_form_on_the_linear_design(tmp_path):
    d, R, cfg = loaded(tmp_path, planted_table([60, 50, 70], "ABA"), motor_basis="linear",
                       motor_constant_precision=1e-4)
    found = search(d, R, cfg)
    for s in found:
        ev = stretch_evidence(d, R, s.start, s.end, cfg.changepoints)
        assert ev.total[s.model] == pytest.approx(s.log_evidence, abs=0.5)
    s = found[1]
    sl = slice(s.start, s.end + 1)
    own = int(np.flatnonzero(d.own[s.model])[0])
    prior = RegressionPrior(1e-4, 1e-4, 1.0, cfg.motor_noise_scale)
    want = direct_log_evidence(d.motor_features[s.model, sl], d.motor[sl, own], prior)
    got = stretch_evidence(d, R, s.start, s.end, cfg.changepoints).motor_by_column[s.model, own]
    assert got == pytest.approx(want, abs=1e-6)


def test_a_mean_shift_under_one_law_is_found_where_it_is(tmp_path):
    d, R, cfg = loaded(tmp_path, mean_shift_table(), **LINEAR)
    found = search(d, R, cfg)
    assert [s.start for s in found] == [0, pytest.approx(80, abs=2)]
    assert {s.model for s in found} == {0}                     # A explains both sides
    quiet = loaded(tmp_path, mean_shift_table(shift=0.0), **LINEAR)
    assert [s.start for s in search(*quiet)] == [0]            # no shift, no cut


def test_return_weight_zero_ignores_the_return(tmp_path):
    d, R, cfg = loaded(tmp_path, planted_table([60, 50, 70], "ABA", noise=1e-2), **LINEAR)
    other = np.random.default_rng(1).standard_normal(len(R)) * 100.0
    assert search(d, other, cfg) == search(d, R, cfg)
    half = SegmentConfig(**{**cfg.to_dict(), "return_weight": 0.5})
    ev = stretch_evidence(d, R, 0, 59, half.changepoints).ret
    full = stretch_evidence(d, R, 0, 59, SegmentConfig(**{**cfg.to_dict(),
                                                          "return_weight": 1.0}).changepoints)
    np.testing.assert_allclose(ev, 0.5 * full.ret)


@pytest.mark.parametrize("field, value", [("motor_basis", "fourier"), ("return_weight", -0.1),
                                          ("return_weight", 2.0), ("return_weight", True),
                                          ("motor_constant_precision", 0.0)])
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        SegmentConfig(**{field: value})
    with pytest.raises(ConfigError, match="return_weight"):
        SegmentConfig(return_weight=0.0, motor="none")


def test_the_settings_are_in_the_per_demo_fingerprint():
    from sas_pipe.segment.stage import settings_fingerprint
    base = json.loads(settings_fingerprint(SegmentConfig()))
    assert (base["motor_basis"], base["return_weight"]) == ("linear", 0.0)
    for k, v in (("motor_basis", "rbf"), ("return_weight", 1.0),
                 ("motor_constant_precision", 1e-8), ("motor_variance", "segment")):
        assert json.loads(settings_fingerprint(SegmentConfig(**{k: v})))[k] == v
    # the merge's settings are not the per-demonstration files' (the merge reruns alone)
    assert settings_fingerprint(SegmentConfig(merge_on="motor")) == settings_fingerprint(
        SegmentConfig())


def test_the_defaults_find_a_mean_shift_beside_a_variable_monotone_in_time(tmp_path):
    # a progress column in A's space (t / (T - 1)): a law linear in the state and a constant
    # cannot take a step in its stride, so the one change is found where it is
    df = mean_shift_table(T=200, at=90, shift=0.15)
    df = df.with_columns(pl.Series("s.a.p", np.arange(200) / 199.0))
    path = tmp_path / "features" / "demo-000000.parquet"
    path.parent.mkdir(parents=True)
    df.write_parquet(path, metadata={"sas_pipe.ranges": json.dumps(
        {**RANGES, "s.a.p": [0.0, 1.0]})})
    cfg = SegmentConfig(abstractions=write_library(tmp_path))
    d = load_demo(path, build_plan(path, cfg), cfg)
    found = search(d, returns(d.reward), cfg)
    assert [s.start for s in found] == [0, pytest.approx(90, abs=2)]

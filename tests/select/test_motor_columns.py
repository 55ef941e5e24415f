"""How select gathers state and action columns from the motor programs, and when a program
counts as active (DESIGN.md, featurize: m in the state, a = its change per step as actions)."""

from __future__ import annotations

import json

import numpy as np
import polars as pl
import pytest

from sas_pipe.artifacts.features import feature_tables
from sas_pipe.artifacts.selection import load_fits
from sas_pipe.constants import RANGES_METADATA_KEY
from sas_pipe.errors import ConfigError, InputFileError
from sas_pipe.fitting.demo import Moments, motor_activity
from sas_pipe.model.config import SelectConfig
from sas_pipe.select.stage import build_plan, select


def _plan(run, lib, actions):
    return {a.name: a for a in build_plan(feature_tables(run), SelectConfig(
        abstractions=lib, actions=actions)).abstractions}


def test_increment_state_is_sensors_and_levels_actions_are_the_changes(synthetic_run):
    run, lib, _ = synthetic_run
    a = _plan(run, lib, "increment")["sig"]
    assert a.basis.columns == ("s.sig.v0", "s.sig.v1", "m.drive.speed", "m.drive.turn")
    assert a.motor_columns == ("a.drive.speed", "a.drive.turn")
    assert a.level_columns == ("m.drive.speed", "m.drive.turn")
    # 2 sensors + 2 levels share the RBF budget: 4 variables tiled alike, plus the constant
    assert a.basis.n_basis == 4 * (SelectConfig().n_rbf // 4) + 1


def test_absolute_state_is_the_sensors_actions_are_the_levels(synthetic_run):
    run, lib, _ = synthetic_run
    a = _plan(run, lib, "absolute")["sig"]
    assert a.basis.columns == ("s.sig.v0", "s.sig.v1")
    assert a.motor_columns == ("m.drive.speed", "m.drive.turn")


def test_the_fit_is_of_the_chosen_columns_and_its_policy_predicts_them(synthetic_run):
    run, lib, _ = synthetic_run
    select(run, SelectConfig(abstractions=lib, trends=False))
    fit = load_fits(run)[("one", "sig")]
    assert fit.motor_columns == ("a.drive.speed", "a.drive.turn")
    rows = pl.concat([pl.read_parquet(p) for p in feature_tables(run)]).filter(
        pl.col("segment") == "one")
    pred = fit.policy(rows)
    # the levels are in the state: a = next command - m is predictable far beyond its mean
    got = rows["a.drive.speed"].to_numpy()
    assert np.mean((pred[:, 0] - got) ** 2) < 0.5 * np.var(got)


def test_a_table_without_change_columns_needs_the_absolute_variant(synthetic_run):
    run, lib, _ = synthetic_run
    # a table as featurize wrote it before the m / a split: no a. columns, none declared
    for p in feature_tables(run):
        df = pl.read_parquet(p)
        ranges = json.loads(pl.read_parquet_metadata(p)[RANGES_METADATA_KEY])
        ranges = {c: r for c, r in ranges.items() if not c.startswith("a.")}
        df.drop([c for c in df.columns if c.startswith("a.")]).write_parquet(
            p, metadata={RANGES_METADATA_KEY: json.dumps(ranges)})
    with pytest.raises(InputFileError, match="--actions absolute") as err:
        build_plan(feature_tables(run), SelectConfig(abstractions=lib))
    assert "\n" not in str(err.value) and "a.drive.*" in str(err.value)
    assert _plan(run, lib, "absolute")["sig"].motor_columns == ("m.drive.speed", "m.drive.turn")


def test_config_rejects_an_unknown_action_kind():
    with pytest.raises(ConfigError, match="actions"):
        SelectConfig(actions="torque")


def test_activity_counts_a_steady_drive_and_not_holding_noise():
    """RMS of the level about zero over the largest magnitude of its range: a steady command
    (its a is 0 after the first step) is as active as its size; noise about 0 is not."""
    ranges = {"m.p.x": (-0.5, 0.5), "m.p.y": (0.0, 0.08)}
    steady = {("s", "m.p.x"): Moments.of(np.full(50, 0.3)),
              ("s", "m.p.y"): Moments.of(np.zeros(50))}
    assert motor_activity(steady, "s", ("m.p.x", "m.p.y"), ranges) == pytest.approx(0.6)
    noise = np.random.default_rng(0).normal(0, 0.002, 400)
    holding = {("s", "m.p.x"): Moments.of(noise)}
    assert motor_activity(holding, "s", ("m.p.x",), ranges) == pytest.approx(
        np.sqrt(np.mean(noise ** 2)) / 0.5)
    assert motor_activity(holding, "s", ("m.p.x",), ranges) < SelectConfig().motor_active_frac
    # a set-point held open (the gripper at 0.07 of [0, 0.08]) is commanded: active
    opened = {("s", "m.p.y"): Moments.of(np.full(10, 0.07))}
    assert motor_activity(opened, "s", ("m.p.y",), ranges) == pytest.approx(0.875)
    assert motor_activity({}, "s", ("m.p.x",), ranges) == 0.0


def test_a_steady_program_is_eligible_and_a_holding_one_is_not(tmp_path):
    from sas_pipe.testing.synthetic import SyntheticSpec, synthetic_demo, write_demo

    spec = SyntheticSpec()
    run = tmp_path / "run"
    for k in range(3):
        df = synthetic_demo(spec, f"d{k}", k)
        # the "hold" program now drives steadily at 0.25 on b: m = 0.25 after the first step
        m = np.full(df.height, 0.25)
        m[0] = 0.0
        df = df.with_columns(pl.Series("m.hold.b", m), pl.Series("a.hold.b", np.r_[0.25, np.zeros(
            df.height - 1)]))
        write_demo(df, run / "features" / f"d{k}.parquet", spec.ranges())
    (run / "library.toml").write_text(spec.library_toml())
    res = select(run, SelectConfig(abstractions=run / "library.toml", trends=False))
    hold = res.selection.filter(pl.col("abstraction") == f"sig@{spec.inactive_motor}")
    assert hold["eligible"].all() and (hold["motor_activity"] > 0.2).all()
    meta = json.loads(pl.read_parquet_metadata(run / "features" / "d0.parquet")[
        RANGES_METADATA_KEY])
    assert meta["a.hold.b"] == [-2.0, 2.0]

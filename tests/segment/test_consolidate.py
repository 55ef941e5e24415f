"""The direct evidence of a stretch, and the merge of adjacent segments (consolidate): known
answers on synthetic tables with planted changepoints, and bad settings."""

import math

import numpy as np
import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.cli import main
from sas_pipe.engine import EngineConfig
from sas_pipe.errors import ConfigError
from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.consolidate import merge_adjacent
from sas_pipe.segment.direct import stretch_evidence
from sas_pipe.segment.evidence import direct_log_evidence
from sas_pipe.segment.stage import segment
from sas_pipe.segment.tables import build_plan, load_demo, returns
from sas_pipe.segment.viterbi import FoundSegment, segment_demo
from tests.segment.synth import RBF_RETURN, planted_table, write_library, write_table

QUIET = EngineConfig(progress=False)


def loaded(tmp_path, df, **kw):
    path = write_table(df, tmp_path / "features" / "demo-000000.parquet")
    cfg = SegmentConfig(abstractions=write_library(tmp_path), **{**RBF_RETURN, **kw})
    plan = build_plan(path, cfg)
    d = load_demo(path, plan, cfg)
    return d, returns(d.reward), cfg, plan


@pytest.mark.parametrize("motor, variance", [("none", "segment"), ("active", "segment"),
                                             ("policy", "segment"), ("policy", "known"),
                                             ("active", "known"), ("policy", "known-idle")])
def test_stretch_evidence_is_the_searchs_own_and_the_closed_form(tmp_path, motor, variance):
    d, R, cfg, _ = loaded(tmp_path, planted_table([60, 50, 70], "ABA"), motor=motor,
                          motor_variance=variance)
    found = segment_demo(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own)
    for s in found:
        ev = stretch_evidence(d, R, s.start, s.end, cfg.changepoints)
        # the search keeps (L+A)^-1 by rank-one updates and its residual by difference
        # (docs/segment.md, "Not done"): agreement to rounding of that order, not to 1e-9
        assert ev.total[s.model] == pytest.approx(s.log_evidence, abs=0.5)
    # the return part alone is the closed-form evidence of evidence.py on the model's basis
    s = found[1]
    Phi = d.features[s.model, s.start:s.end + 1]
    want = direct_log_evidence(Phi, R[s.start:s.end + 1], cfg.return_prior)
    got = stretch_evidence(d, R, s.start, s.end, cfg.changepoints).ret[s.model]
    assert got == pytest.approx(want, abs=1e-5)   # Cholesky against solve: rounding only


@pytest.mark.parametrize("part", ["return", "total"])
def test_a_split_inside_one_abstractions_stretch_is_merged_and_the_planted_one_kept(tmp_path,
                                                                                  part):
    d, R, cfg, plan = loaded(tmp_path, planted_table([80, 60], "AB"))
    a, b = [m.name for m in plan.models].index("A"), [m.name for m in plan.models].index("B")
    over = [FoundSegment(0, 39, a, 0.0), FoundSegment(40, 79, a, 0.0),
            FoundSegment(80, 139, b, 0.0)]
    out = merge_adjacent(d, R, over, cfg.changepoints, part)
    assert [(s.start, s.end, s.model) for s in out] == [(0, 79, a), (80, 139, b)]
    whole = stretch_evidence(d, R, 0, 79, cfg.changepoints)
    assert out[0].log_evidence == pytest.approx(float(whole.total[a]))


def test_none_changes_nothing_and_a_huge_threshold_merges_everything(tmp_path):
    d, R, cfg, _ = loaded(tmp_path, planted_table([60, 50, 70], "ABA"))
    found = segment_demo(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own)
    assert merge_adjacent(d, R, found, cfg.changepoints, "none") == found
    # threshold 0: the planted boundaries are supported, nothing merges
    kept = merge_adjacent(d, R, found, cfg.changepoints, "total", 0.0)
    assert [(s.start, s.end, s.model) for s in kept] == [(s.start, s.end, s.model)
                                                         for s in found]
    one = merge_adjacent(d, R, found, cfg.changepoints, "total", 1e12)
    assert [(s.start, s.end) for s in one] == [(0, 179)]


def test_the_stage_consolidates_when_asked_and_keeps_the_planted_boundaries(tmp_path):
    lib = write_library(tmp_path)
    for i in range(2):
        write_table(planted_table([60 + 5 * i, 50, 70], "ABA", seed=i, demo_id=f"demo-{i:06d}"),
                    tmp_path / "run" / "features" / f"demo-{i:06d}.parquet")
    plain = segment(tmp_path / "run", SegmentConfig(abstractions=lib), QUIET).segments
    merged = segment(tmp_path / "run", SegmentConfig(abstractions=lib, consolidate="return"),
                     QUIET)
    assert merged.skipped == 0       # another setting: every table segmented again
    assert merged.segments.select("demo_id", "start_step", "end_step", "abstraction").equals(
        plain.select("demo_id", "start_step", "end_step", "abstraction"))
    everything = segment(tmp_path / "run", SegmentConfig(
        abstractions=lib, consolidate="total", consolidate_min_log_bf=1e12), QUIET).segments
    assert everything.group_by("demo_id").len()["len"].to_list() == [1, 1]


@pytest.mark.parametrize("field, value", [("consolidate", "bogus"),
                                          ("motor_variance", "bogus"),
                                          ("consolidate_min_log_bf", math.nan),
                                          ("consolidate_min_log_bf", "1"),
                                          ("min_segment_steps", 0)])
def test_bad_settings_are_one_line_errors(field, value):
    with pytest.raises(ConfigError, match=field) as err:
        SegmentConfig(**{field: value})
    assert "\n" not in str(err.value)


def test_cli_bad_minimum_is_one_line_and_writes_nothing(tmp_path):
    write_table(planted_table([60, 50], "AB"), tmp_path / "run" / "features" / "d.parquet")
    res = CliRunner().invoke(main, ["segment", str(tmp_path / "run"), "--min-segment-steps",
                                    "0"])
    assert res.exit_code != 0
    assert res.output.startswith("error: ") and res.output.count("\n") == 1
    assert "min_segment_steps" in res.output
    assert not (tmp_path / "run" / "segmentation").exists()


def test_direct_evidence_of_a_flat_stretch_is_finite(tmp_path):
    df = planted_table([40], "A", noise=0.0).with_columns(
        pl.lit(0.5).alias("s.a.x"), pl.lit(0.5).alias("s.b.x"))
    d, R, cfg, _ = loaded(tmp_path, df)
    ev = stretch_evidence(d, R, 0, 39, cfg.changepoints)
    assert np.isfinite(ev.total).all()


def settling_table(jump: bool) -> pl.DataFrame:
    """nav drives at 0.5 for 40 steps, then its command ramps down to 0 over 20 steps (the law
    settling: continuous) or, with `jump`, stays at 0.5 and drops to 0 in one step at 60; from
    step 60 on nothing drives."""
    df = planted_table([100], "A")
    t = np.arange(100)
    level = np.where(t < 40, 0.5, np.where(t < 60, 0.5 * (59 - t) / 19, 0.0))
    if jump:
        level = np.where(t < 60, 0.5, 0.0)
    rng = np.random.default_rng(1)
    return df.with_columns(pl.Series("m.nav.speed", level + 1e-3 * rng.standard_normal(100)))


@pytest.mark.parametrize("jump, want", [(False, [(0, 99)]), (True, [(0, 59), (60, 99)])])
def test_a_cut_where_the_command_settles_into_its_noise_is_dropped(tmp_path, jump, want):
    from sas_pipe.segment.consolidate import drop_settling

    d, R, cfg, plan = loaded(tmp_path, settling_table(jump))
    a = [m.name for m in plan.models].index("A")
    found = [FoundSegment(0, 59, a, 0.0), FoundSegment(60, 99, a, 0.0)]
    got = drop_settling(d, R, found, cfg.changepoints, 3.0, 0.05, 0.01)
    assert [(s.start, s.end) for s in got] == want
    if len(got) == 1:   # the joined segment takes its best model and that model's evidence
        ev = stretch_evidence(d, R, 0, 99, cfg.changepoints).total
        assert got[0].model == int(ev.argmax()) and got[0].log_evidence == float(ev.max())
    # 0 keeps every cut
    assert drop_settling(d, R, found, cfg.changepoints, 0.0, 0.05, 0.01) == found


def test_a_program_that_copies_another_is_that_program_for_the_merge(tmp_path):
    from sas_pipe.segment.tables import DemoData

    rng = np.random.default_rng(0)
    arm = rng.standard_normal((30, 2))
    motor = np.column_stack([arm, arm[:, 0], rng.standard_normal(30)])  # grasped = arm's q0
    cols = (np.array([0, 1]), np.array([2]), np.array([3]))
    d = DemoData("d", np.arange(30), np.zeros(30), np.zeros((1, 30, 1)), np.ones((1, 1)),
                 motor, np.zeros((1, 4), dtype=bool), program_columns=cols)
    assert d.merge_program(["arm", "grasped_arm", "nav"]) == ["arm", "arm", "nav"]


def test_the_merge_reads_the_driving_program_from_the_commands_not_the_model(tmp_path):
    from sas_pipe.segment.stage import driving_program

    # planted_table: nav drives in A's segments, arm in B's (whatever model explains them)
    d, _, _, _ = loaded(tmp_path, planted_table([60, 50], "AB"))
    names = list(dict.fromkeys(["nav", "arm"]))
    nav, arm = [names.index(p) for p in ("nav", "arm")]
    assert driving_program(d, 0, 59) == nav and driving_program(d, 60, 109) == arm


def smooth_table(kind: str) -> pl.DataFrame:
    """nav drives for 120 steps: one smooth hump (a law nonlinear in the state, one law), a
    kink at step 60 (the slope changes from +0.01 to -0.01 a step: a change of law with the
    level continuous), or a 0.3 jump at step 60; noise sd 0.01 of the range."""
    df = planted_table([120], "A")
    t = np.arange(120, dtype=float)
    level = {"hump": 0.2 + 0.4 * np.sin(np.pi * t / 119),
             "kink": 0.2 + np.where(t < 60, 0.01 * t, 0.6 - 0.01 * (t - 60)),
             "jump": 0.2 + 0.002 * t + np.where(t >= 60, 0.3, 0.0)}[kind]
    rng = np.random.default_rng(2)
    return df.with_columns(pl.Series("m.nav.speed", level + 0.02 * rng.standard_normal(120)))


@pytest.mark.parametrize("kind, want", [("hump", [(0, 119)]), ("kink", [(0, 59), (60, 119)]),
                                        ("jump", [(0, 59), (60, 119)])])
def test_a_cut_in_one_smooth_curve_is_dropped_a_break_kept(tmp_path, kind, want):
    from sas_pipe.segment.consolidate import drop_smooth, smooth_f

    d, R, cfg, plan = loaded(tmp_path, smooth_table(kind))
    a = [m.name for m in plan.models].index("A")
    found = [FoundSegment(0, 59, a, 0.0), FoundSegment(60, 119, a, 0.0)]
    got = drop_smooth(d, R, found, cfg.changepoints, 3.0, 0.01)
    assert [(s.start, s.end) for s in got] == want
    if len(got) == 1:   # the joined segment takes its best model and that model's evidence
        ev = stretch_evidence(d, R, 0, 119, cfg.changepoints).total
        assert got[0].model == int(ev.argmax()) and got[0].log_evidence == float(ev.max())
    assert (smooth_f(d.motor, 0, 60, 119, 0.01) < 3.0) == (kind == "hump")
    assert drop_smooth(d, R, found, cfg.changepoints, 0.0, 0.01) == found   # 0: off


def test_a_cut_next_to_a_short_pulse_is_kept(tmp_path):
    """A cut 4 steps before a 5-step pulse (a short phase) at the end of a 10-step segment:
    both fits of the window miss the pulse, so smooth_f is small; the jump beside the cut
    keeps it."""
    from sas_pipe.segment.consolidate import drop_smooth, smooth_f

    df = smooth_table("hump")
    x = df["m.nav.speed"].to_numpy().copy()
    x[64:69] -= 0.5
    d, R, cfg, plan = loaded(tmp_path, df.with_columns(pl.Series("m.nav.speed", x)))
    a = [m.name for m in plan.models].index("A")
    found = [FoundSegment(0, 59, a, 0.0), FoundSegment(60, 69, a, 0.0),
             FoundSegment(70, 119, a, 0.0)]
    assert smooth_f(d.motor, 0, 60, 69, 0.01) < 3.0
    assert drop_smooth(d, R, found, cfg.changepoints, 3.0, 0.01) == found


@pytest.mark.parametrize("first, cut_at_min", [("next", False), ("recorded", True)])
def test_the_first_steps_level_is_the_seconds(tmp_path, first, cut_at_min):
    """One law all along, but the log's first level is 0 (set before the first command): as
    recorded the search isolates it in a segment of the minimum length; with `next` it does
    not."""
    from sas_pipe.segment.stage import search

    df = planted_table([100], "A")
    rng = np.random.default_rng(3)
    x = 0.5 + 0.01 * rng.standard_normal(100)
    x[0] = 0.0
    path = write_table(df.with_columns(pl.Series("m.nav.speed", x)),
                       tmp_path / "features" / "demo-000000.parquet")
    cfg = SegmentConfig(abstractions=write_library(tmp_path), first_level=first)  # defaults
    d = load_demo(path, build_plan(path, cfg), cfg)
    R = returns(d.reward)
    assert (d.motor[0] == d.motor[1]).all() == (first == "next")
    starts = [s.start for s in search(d, R, cfg)]
    assert (cfg.min_segment_steps in starts) == cut_at_min

"""The driving-program penalty (viterbi.segment_demo with levels, the driving-set prior): the driving set of a segment from
its command levels, the search against brute force over every segmentation of a small
demonstration, penalty 0 against the search without it, the switch off leaving the stage's
output and files as they were, and bad settings."""

import itertools
import json
import math

import numpy as np
import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.cli import main
from sas_pipe.engine import EngineConfig
from sas_pipe.errors import ConfigError
from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.direct import stretch_evidence
from sas_pipe.segment.stage import segment, settings_fingerprint
from sas_pipe.segment.tables import DemoData, build_plan, load_demo, returns
from sas_pipe.segment.viterbi import driver_signatures, segment_demo
from tests.segment.synth import RBF_RETURN, planted_table, write_library, write_table
from tests.segment.test_program_penalty import compositions, reference_single_map

QUIET = EngineConfig(progress=False)
GROUPS = [np.array([0]), np.array([1])]     # two programs of one command level each


def small_demo(seed: int, T: int = 12, gap: int = 0) -> tuple[DemoData, np.ndarray]:
    """T steps, 3 models of 2 random features and a constant. The return follows model 0's
    features for the first third, model 1's after; the first command level drives at 0.5 in
    the first third and at -0.3 in the second (a new set-point of the same program), the
    second level at 0.4 in the last third: the planted driving sets are {0}, {0}, {1}, and
    at penalty 0 the MAP cuts at both, so a large penalty must remove or move the first.
    With `gap`, the second level starts `gap` steps late: nothing drives in between."""
    rng = np.random.default_rng(seed)
    Q, N = 3, 3
    feats = np.ones((Q, T, N))
    feats[:, :, :2] = rng.uniform(0, 1, (Q, T, 2))
    a, b = T // 3, 2 * T // 3
    R = np.concatenate([feats[0, :a, :2] @ [30.0, -20.0], feats[1, a:, :2] @ [-25.0, 35.0]])
    R += 0.05 * rng.standard_normal(T)
    lev0 = np.r_[np.full(a, 0.5), np.full(b - a, -0.3), np.zeros(T - b)]
    lev0 += 0.01 * rng.standard_normal(T)
    lev1 = np.r_[np.zeros(b + gap), np.full(T - b - gap, 0.4)] + 0.01 * rng.standard_normal(T)
    motor = np.column_stack([lev0, lev1])
    own = np.array([[True, False], [True, False], [False, True]])
    lam = np.tile([1e-2, 1e-2, 1e-8], (Q, 1))
    d = DemoData("d", np.arange(T), np.zeros(T), feats, lam, motor, own, np.array([0, 0, 1]),
                 motor.copy(), tuple(GROUPS))
    return d, R


def signature(levels: np.ndarray, s: int, e: int, frac: float = 0.05) -> int:
    L = levels[s:e + 1]
    return int(driver_signatures((L * L).sum(axis=0)[None], np.array([e - s + 1.0]), GROUPS,
                                 frac)[0])


def test_the_driving_set_is_the_groups_whose_rms_level_exceeds_the_threshold():
    levels = np.array([[0.0, 0.1], [0.0, -0.1], [0.04, 0.0], [0.06, 0.0]])
    ssq = np.array([(levels[:2] ** 2).sum(0), (levels[2:] ** 2).sum(0), (levels ** 2).sum(0)])
    n = np.array([2.0, 2.0, 4.0])
    # segment 0..1: only column 1 (rms 0.1); 2..3: column 0 (rms 0.051) only; all: both
    # (column 0's rms 0.036 < 0.05, column 1's 0.071)
    assert driver_signatures(ssq, n, GROUPS, 0.05).tolist() == [0b10, 0b01, 0b10]
    # a program group drives when any of its levels does
    assert driver_signatures(ssq, n, [np.array([0, 1])], 0.05).tolist() == [1, 1, 1]


def penalised(a: int, b: int, idle: str) -> bool:
    return a == b or (idle == "penalised" and (a == 0 or b == 0))


def all_segmentations(d: DemoData, R: np.ndarray, cfg: SegmentConfig, idle: str = "set"):
    """Every segmentation into segments of at least min_segment_steps, every model
    assignment: (log probability without the penalty, penalised changepoints, segments)."""
    cp = cfg.changepoints
    T, Q = len(R), d.features.shape[0]
    p = 1.0 / cfg.expected_segment_steps
    ev = {(s, e): stretch_evidence(d, R, s, e, cp).total for s in range(T) for e in range(s, T)}
    out = []
    for parts in compositions(T, cfg.min_segment_steps):
        bounds = np.cumsum((0,) + parts)
        spans = [(int(bounds[i]), int(bounds[i + 1]) - 1) for i in range(len(parts))]
        sigs = [signature(d.levels, s, e) for s, e in spans]
        same = sum(int(penalised(a, b, idle)) for a, b in itertools.pairwise(sigs))
        for models in itertools.product(range(Q), repeat=len(spans)):
            score = sum(math.log(p) + (e - s) * math.log1p(-p) - math.log(Q) + ev[s, e][q]
                        for (s, e), q in zip(spans, models))
            out.append((score, same, tuple((s, e, q) for (s, e), q in zip(spans, models))))
    return out


@pytest.mark.parametrize("seed, gap, idle", [(0, 0, "set"), (1, 0, "set"), (23, 0, "set"),
                                             (0, 2, "set"), (0, 2, "penalised"),
                                             (1, 2, "penalised"), (4, 3, "penalised")])
def test_the_search_finds_the_brute_force_map_under_every_penalty(seed, gap, idle):
    d, R = small_demo(seed, gap=gap)
    every = all_segmentations(d, R, SegmentConfig(min_segment_steps=2), idle)
    winners = set()
    for penalty in (0.0, 8.0, 30.0, 45.0, 100.0, 1e4):
        # 20 particles > 12 steps: nothing is pruned, so the search must be exact
        cfg = SegmentConfig(min_segment_steps=2, max_particles=20, driver_penalty=penalty,
                            driver_idle=idle)
        scores = [(base - penalty * same, seg) for base, same, seg in every]
        best = max(s for s, _ in scores)
        argmax = {seg for s, seg in scores if s > best - 1e-6}
        found = segment_demo(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own,
                             levels=d.levels, groups=GROUPS)
        got = tuple((s.start, s.end, s.model) for s in found)
        assert {seg: s for s, seg in scores}[got] == pytest.approx(best, abs=1e-4)
        assert got in argmax
        winners.add(got)
    assert len(winners) >= 2          # the penalty changes the answer
    # with a prohibitive penalty no two neighbouring segments share a driving set (and with
    # "penalised" none next to another is idle)
    sigs = [signature(d.levels, s, e) for s, e, _ in got]
    assert not any(penalised(a, b, idle) for a, b in itertools.pairwise(sigs))


def test_an_idle_segment_is_penalised_only_with_the_idle_rule(tmp_path):
    # "ABA" with B's command level at zero: nothing drives in steps 60..89, so the driving
    # sets are {nav}, {}, {nav}: two driver changes under "set", two penalised changepoints
    # under "penalised" (and nav is the only program that ever drives, so no cut survives)
    lib = write_library(tmp_path)
    df = planted_table([60, 30, 60], "ABA", seed=1)
    q0 = df["m.arm.q0"].to_numpy().copy()
    q0[60:90] -= 0.5
    write_table(df.with_columns(pl.Series("m.arm.q0", q0)),
                tmp_path / "run" / "features" / "d.parquet")
    starts = {}
    for idle in ("set", "penalised"):
        starts[idle] = segment(tmp_path / "run", SegmentConfig(
            abstractions=lib, driver_penalty=1e6, driver_idle=idle), QUIET).segments[
            "start_step"].to_list()
    assert starts["set"] == [0, 60, 90]
    assert starts["penalised"] == [0]


def test_the_penalty_is_not_dodged_by_another_model():
    # the planted driving sets are {0} for steps 0..7 and {1} after: without the penalty the
    # MAP cuts at 4 (model 0 -> model 1, a new set-point of the same level) and 8; under a
    # prohibitive one it keeps the cut at 8 (a change of driver) and drops the one at 4,
    # though a model of the other program could explain either part
    d, R = small_demo(0)
    base = SegmentConfig(min_segment_steps=2, max_particles=20)
    free = segment_demo(R, d.features, d.precisions, base.changepoints, d.motor, d.own,
                        d.program)
    assert [s.start for s in free] == [0, 4, 8]
    cfg = SegmentConfig(min_segment_steps=2, max_particles=20, driver_penalty=1e4)
    got = segment_demo(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own,
                       levels=d.levels, groups=GROUPS)
    sigs = [signature(d.levels, s.start, s.end) for s in got]
    assert all(a != b for a, b in itertools.pairwise(sigs))
    assert 8 in [s.start for s in got]


@pytest.mark.parametrize("motor, particles", [("policy", 4), ("policy", 30), ("none", 3),
                                              ("active", 5)])
def test_penalty_zero_is_the_search_without_it_exactly(tmp_path, motor, particles):
    path = write_table(planted_table([40, 30, 25, 45], "ABAB", seed=3),
                       tmp_path / "features" / "demo-000000.parquet")
    cfg = SegmentConfig(abstractions=write_library(tmp_path), motor=motor,
                        max_particles=particles, min_segment_steps=5, **RBF_RETURN)
    d = load_demo(path, build_plan(path, cfg), cfg)
    R = returns(d.reward)
    want = reference_single_map(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own)
    for unit in ("program", "column"):
        for idle in ("set", "penalised"):
            c = SegmentConfig(abstractions=cfg.abstractions, motor=motor,
                              max_particles=particles, min_segment_steps=5, driver_idle=idle,
                              **RBF_RETURN)
            got = segment_demo(R, d.features, d.precisions, c.changepoints, d.motor, d.own,
                               levels=d.levels, groups=d.driver_groups(unit))
            assert got == want       # starts, ends, models and evidences, bit for bit


def test_the_switch_off_leaves_the_output_and_files_as_they_were(tmp_path):
    lib = write_library(tmp_path)
    for i, (lengths, owners) in enumerate([([60, 50, 70], "ABA"), ([40, 45, 30], "BAB")]):
        write_table(planted_table(lengths, owners, seed=i, demo_id=f"demo-{i:06d}"),
                    tmp_path / "run" / "features" / f"demo-{i:06d}.parquet")
    # (settle_z off: the settling rule reads --driver-active-frac too)
    old = segment(tmp_path / "run", SegmentConfig(abstractions=lib, settle_z=0.0), QUIET)
    before = {p.name: p.read_bytes()
              for p in (tmp_path / "run" / "segmentation" / "demos").iterdir()}
    # the explicit switch off (any unit or threshold) is the same settings: every per-table
    # file is reused, and segments.parquet is the same
    res = segment(tmp_path / "run", SegmentConfig(abstractions=lib, driver_penalty=0.0,
                                                  driver_unit="column", settle_z=0.0,
                                                  driver_active_frac=0.2), QUIET)
    assert res.skipped == 2
    assert res.segments.equals(old.segments)
    after = {p.name: p.read_bytes()
             for p in (tmp_path / "run" / "segmentation" / "demos").iterdir()}
    assert after == before


def test_a_driver_switch_is_not_penalised(tmp_path):
    # A's segments drive nav, B's arm (synth.py): the planted cuts change the driving set
    lib = write_library(tmp_path)
    write_table(planted_table([60, 50, 70], "ABA"), tmp_path / "run" / "features" / "d.parquet")
    segs = {}
    for pen in (0.0, 1e6):
        segs[pen] = segment(tmp_path / "run", SegmentConfig(
            abstractions=lib, driver_penalty=pen), QUIET).segments
    assert segs[1e6]["abstraction"].to_list() == ["A", "B", "A"]
    assert segs[1e6]["start_step"].to_list() == segs[0.0]["start_step"].to_list()


def _jump_table(lengths: list[int], owners: str) -> pl.DataFrame:
    """planted_table with A's sensor jumping back at step 60 (inside A's first 120 steps,
    the same command on both sides): the return's fit asks for a cut there."""
    df = planted_table(lengths, owners, seed=2)
    x = df["s.a.x"].to_numpy().copy()
    x[60:120] -= x[60] - 0.2
    return df.with_columns(pl.Series("s.a.x", x))


@pytest.mark.parametrize("unit", ["program", "column"])
def test_a_cut_inside_one_driver_is_removed(tmp_path, unit):
    lib = write_library(tmp_path)
    write_table(_jump_table([60, 60], "AA"), tmp_path / "run" / "features" / "d.parquet")
    free = segment(tmp_path / "run", SegmentConfig(abstractions=lib, **RBF_RETURN),
                   QUIET).segments
    assert free["start_step"].to_list() == [0, 60]
    pen = segment(tmp_path / "run", SegmentConfig(abstractions=lib, driver_penalty=1e6,
                                                  driver_unit=unit, **RBF_RETURN),
                  QUIET).segments
    assert pen["start_step"].to_list() == [0]


def test_a_step_of_the_next_driver_changes_the_driving_set(tmp_path):
    # The driving set is read from the segment's commands by the RMS rule, so a segment that
    # takes in one step of the next segment's drive (B's 0.5, rms 0.064 over 61 steps) drives
    # both programs: under a prohibitive penalty the search keeps the cut inside A by
    # moving the A -> B cut one step late (the rule's known dodge, docs/segment.md)
    lib = write_library(tmp_path)
    write_table(_jump_table([60, 60, 50], "AAB"), tmp_path / "run" / "features" / "d.parquet")
    pen = segment(tmp_path / "run", SegmentConfig(abstractions=lib, driver_penalty=1e6,
                                                  **RBF_RETURN), QUIET).segments
    assert pen["start_step"].to_list() == [0, 60, 121]


def test_settings_fingerprint_only_changes_when_the_penalty_is_on():
    base = settings_fingerprint(SegmentConfig(settle_z=0.0))
    assert "driver" not in base
    assert settings_fingerprint(SegmentConfig(driver_unit="column", settle_z=0.0)) == base
    # the settling rule (on by default) reads the activity threshold, and only that
    settled = settings_fingerprint(SegmentConfig())
    assert "driver_active_frac" in settled and "driver_unit" not in settled
    assert settings_fingerprint(SegmentConfig(driver_active_frac=0.2)) != settled
    on = settings_fingerprint(SegmentConfig(driver_penalty=50.0))
    assert on != base
    assert on != settings_fingerprint(SegmentConfig(driver_penalty=50.0, driver_unit="column"))
    assert "driver_idle" not in on      # files made before the idle rule stay valid
    assert on != settings_fingerprint(SegmentConfig(driver_penalty=50.0,
                                                    driver_idle="penalised"))


@pytest.mark.parametrize("field, value", [
    ("driver_penalty", -1.0), ("driver_penalty", math.nan), ("driver_penalty", math.inf),
    ("driver_penalty", "10"), ("driver_penalty", True), ("driver_unit", "model"),
    ("driver_active_frac", 0.0), ("driver_active_frac", 1.5), ("driver_active_frac", "x"),
    ("driver_idle", "joins")])
def test_bad_setting_is_a_one_line_error(field, value):
    with pytest.raises(ConfigError, match=field) as err:
        SegmentConfig(**{field: value})
    assert "\n" not in str(err.value)


def test_not_together_with_the_same_program_penalty():
    with pytest.raises(ConfigError, match="same_program_penalty") as err:
        SegmentConfig(driver_penalty=10.0, same_program_penalty=10.0)
    assert "\n" not in str(err.value)


def test_the_driver_penalty_needs_the_command_levels():
    d, R = small_demo(0)
    cfg = SegmentConfig(min_segment_steps=2, driver_penalty=5.0)
    with pytest.raises(ValueError, match="command levels"):
        segment_demo(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own, d.program)


def test_cli_passes_the_settings_and_refuses_a_bad_one(tmp_path):
    lib = write_library(tmp_path)
    write_table(planted_table([60, 50], "AB"), tmp_path / "run" / "features" / "d.parquet")
    res = CliRunner().invoke(main, ["segment", str(tmp_path / "run"), "--abstractions",
                                    str(lib), "--driver-penalty", "-3"])
    assert res.exit_code != 0 and res.output.count("\n") == 1
    assert "driver_penalty" in res.output
    res = CliRunner().invoke(main, ["segment", str(tmp_path / "run"), "--abstractions",
                                    str(lib), "--driver-penalty", "40", "--driver-unit",
                                    "column"])
    assert res.exit_code == 0, res.output
    conf = json.loads((tmp_path / "run" / "manifest.json").read_text())["stages"]["segment"][
        "config"]
    assert conf["driver_penalty"] == 40.0 and conf["driver_unit"] == "column"


def test_the_search_refuses_both_penalties_together():
    d, R = small_demo(0)
    cfg = SegmentConfig(min_segment_steps=2).changepoints
    both = type(cfg)(**{**cfg.__dict__, "same_program_penalty": 5.0, "driver_penalty": 5.0})
    with pytest.raises(ValueError, match="do not go together"):
        segment_demo(R, d.features, d.precisions, both, d.motor, d.own, d.program,
                     levels=d.levels, groups=GROUPS)

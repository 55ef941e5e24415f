"""The same-program changepoint penalty (viterbi.py): the per-program recursion against brute
force over every segmentation of a small demonstration, penalty 0 against the single-MAP search
it replaced, and bad settings."""

import itertools
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from sas_pipe.cli import main
from sas_pipe.engine import EngineConfig
from sas_pipe.errors import ConfigError
from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.direct import stretch_evidence
from sas_pipe.segment.evidence import RunningEvidence
from sas_pipe.segment.stage import segment, settings_fingerprint
from sas_pipe.segment.tables import DemoData, build_plan, load_demo, returns
from sas_pipe.segment.viterbi import FoundSegment, _log_evidence, _log_geometric, segment_demo
from tests.segment.synth import RBF_RETURN, planted_table, write_library, write_table

QUIET = EngineConfig(progress=False)
PROGRAM = np.array([0, 0, 1])          # models 0 and 1 drive one program, model 2 another


def small_demo(seed: int, T: int = 12) -> DemoData:
    """T steps, 3 models of 2 random features and a constant; the return follows model 0's
    features for the first half and model 1's (the same program) after, and the first motor
    column (models 0 and 1's program) changes its level there: at penalty 0 the MAP is the
    planted split 0 | 1; a large penalty makes it take model 2's program for the second half
    or between the two."""
    rng = np.random.default_rng(seed)
    Q, N = 3, 3
    feats = np.ones((Q, T, N))
    feats[:, :, :2] = rng.uniform(0, 1, (Q, T, 2))
    h = T // 2
    R = np.concatenate([feats[0, :h, :2] @ [30.0, -20.0], feats[1, h:, :2] @ [-25.0, 35.0]])
    R += 0.05 * rng.standard_normal(T)
    drive = np.r_[np.full(h, 0.5), np.full(T - h, -0.3)]
    motor = np.column_stack([drive + 0.01 * rng.standard_normal(T),
                             0.01 * rng.standard_normal(T)])
    own = np.array([[True, False], [True, False], [False, True]])
    lam = np.tile([1e-2, 1e-2, 1e-8], (Q, 1))
    return DemoData("d", np.arange(T), np.zeros(T), feats, lam, motor, own, PROGRAM), R


def compositions(T: int, least: int):
    """Every way to cut 0..T-1 into consecutive parts of at least `least` steps."""
    if T == 0:
        yield ()
        return
    for first in range(least, T + 1):
        for rest in compositions(T - first, least):
            yield (first,) + rest


def all_segmentations(d: DemoData, R: np.ndarray, cfg: SegmentConfig):
    """Every segmentation of the demonstration into segments of at least min_segment_steps,
    with every model assignment: (log probability without the penalty, number of
    same-program changepoints, ((start, end, model), ...)), the evidence computed directly."""
    cp = cfg.changepoints
    T, Q = len(R), d.features.shape[0]
    p = 1.0 / cfg.expected_segment_steps
    ev = {(s, e): stretch_evidence(d, R, s, e, cp).total for s in range(T) for e in range(s, T)}
    out = []
    for parts in compositions(T, cfg.min_segment_steps):
        bounds = np.cumsum((0,) + parts)
        spans = [(int(bounds[i]), int(bounds[i + 1]) - 1) for i in range(len(parts))]
        for models in itertools.product(range(Q), repeat=len(spans)):
            score = sum(math.log(p) + (e - s) * math.log1p(-p) - math.log(Q) + ev[s, e][q]
                        for (s, e), q in zip(spans, models))
            same = sum(int(PROGRAM[a] == PROGRAM[b]) for a, b in itertools.pairwise(models))
            out.append((score, same, tuple((s, e, q) for (s, e), q in zip(spans, models))))
    return out


@pytest.mark.parametrize("seed", [0, 1, 23])
def test_the_search_finds_the_brute_force_map_under_every_penalty(seed):
    # seed 23 catches the approximation that keeps one MAP[t] and only its best program (at
    # penalty 45 it ends 4.8 nats below the MAP: the best prefix of a segment is not always
    # the best prefix of its start)
    d, R = small_demo(seed)
    every = all_segmentations(d, R, SegmentConfig(min_segment_steps=2))
    winners = set()
    for penalty in (0.0, 8.0, 30.0, 45.0, 100.0, 1e4):
        # 20 particles > 12 steps: nothing is pruned, so the search must be exact
        cfg = SegmentConfig(min_segment_steps=2, max_particles=20, same_program_penalty=penalty)
        scores = [(base - penalty * same, seg) for base, same, seg in every]
        best = max(s for s, _ in scores)
        argmax = {seg for s, seg in scores if s > best - 1e-6}
        found = segment_demo(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own,
                             d.program)
        got = tuple((s.start, s.end, s.model) for s in found)
        # the search's evidence is by rank-one updates, brute force's by Cholesky: rounding
        assert {seg: s for s, seg in scores}[got] == pytest.approx(best, abs=1e-4)
        assert got in argmax
        winners.add(got)
    # the penalties change the answer (else the test could not tell the recursions apart);
    # seed 1's answer at the large penalties is 0 | 2 | 1, whose last segment's best prefix
    # ends in the other program
    assert len(winners) >= 2
    # with a prohibitive penalty no two neighbouring segments share a program
    assert all(PROGRAM[a[2]] != PROGRAM[b[2]] for a, b in itertools.pairwise(got))


def reference_single_map(y, phi, lam, cfg, motor, own):
    """The search before the penalty (one MAP[t]; commit 956dc83's segment_demo, verbatim in
    its recursion): what penalty 0 must reproduce."""
    T, Q = len(y), phi.shape[0]
    targets = np.column_stack([y, motor]) if cfg.motor != "none" else y[:, None]
    C, K = targets.shape[1], cfg.max_particles
    run = RunningEvidence(lam, C, K)
    p_end = 1.0 / cfg.expected_segment_steps
    log_pq = -math.log(Q)
    MAP = np.full(T + 1, -np.inf)
    MAP[0] = 0.0
    back_start = np.full(T + 1, -1, dtype=np.int64)
    back_model = np.full(T + 1, -1, dtype=np.int64)
    back_ev = np.full(T + 1, np.nan)
    starts = np.full(K, -1, dtype=np.int64)
    weight = np.full(K, -np.inf)
    sums = np.zeros((K, C))
    for t in range(T):
        if np.isfinite(MAP[t]):
            free = np.flatnonzero(starts < 0)
            slot = int(free[0]) if len(free) else int(np.argmin(weight))
            run.reset(slot)
            starts[slot], sums[slot] = t, 0.0
        run.update(phi[:, t, :], targets[t])
        sums += targets[t]
        live = starts >= 0
        ev = _log_evidence(run, sums, cfg, own)
        length = (t - starts + 1).astype(np.float64)
        log_g, log_survive = _log_geometric(length, p_end)
        base = np.where(live[:, None], ev + log_pq + MAP[np.maximum(starts, 0)][:, None],
                        -np.inf)
        end = np.where((length >= cfg.min_segment_steps)[:, None], base + log_g[:, None], -np.inf)
        k, q = np.unravel_index(int(np.argmax(end)), end.shape)
        if np.isfinite(end[k, q]):
            MAP[t + 1] = end[k, q]
            back_start[t + 1], back_model[t + 1], back_ev[t + 1] = starts[k], q, ev[k, q]
        weight = np.where(live, base.max(axis=1) + log_survive, -np.inf)
    out, t = [], T
    while t > 0:
        s = int(back_start[t])
        out.append(FoundSegment(s, t - 1, int(back_model[t]), float(back_ev[t])))
        t = s
    return out[::-1]


@pytest.mark.parametrize("motor, particles", [("policy", 4), ("policy", 30), ("none", 3),
                                              ("active", 5)])
def test_penalty_zero_is_the_single_map_search_exactly(tmp_path, motor, particles):
    # a bound of 3-5 particles prunes hard, so the pruning must also be the same
    path = write_table(planted_table([40, 30, 25, 45], "ABAB", seed=3),
                       tmp_path / "features" / "demo-000000.parquet")
    cfg = SegmentConfig(abstractions=write_library(tmp_path), motor=motor,
                        max_particles=particles, min_segment_steps=5, **RBF_RETURN)
    d = load_demo(path, build_plan(path, cfg), cfg)
    R = returns(d.reward)
    want = reference_single_map(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own)
    got = segment_demo(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own, d.program)
    assert got == want          # starts, ends, models and evidences, bit for bit
    d2, R2 = small_demo(5, T=60)
    cfg2 = SegmentConfig(min_segment_steps=3, max_particles=6)
    assert (segment_demo(R2, d2.features, d2.precisions, cfg2.changepoints, d2.motor, d2.own,
                         d2.program)
            == reference_single_map(R2, d2.features, d2.precisions, cfg2.changepoints,
                                    d2.motor, d2.own))


def test_a_cross_program_switch_is_not_penalised(tmp_path):
    # A and B drive different programs (synth.py): no penalty touches the planted switches
    lib = write_library(tmp_path)
    write_table(planted_table([60, 50, 70], "ABA"), tmp_path / "run" / "features" / "d.parquet")
    segs = {}
    for pen in (0.0, 1e6):
        segs[pen] = segment(tmp_path / "run", SegmentConfig(
            abstractions=lib, same_program_penalty=pen), QUIET).segments
    assert segs[1e6]["abstraction"].to_list() == ["A", "B", "A"]
    assert segs[1e6]["start_step"].to_list() == segs[0.0]["start_step"].to_list()


def test_penalty_zero_keeps_the_settings_fingerprint_and_others_change_it():
    base = settings_fingerprint(SegmentConfig())
    assert "same_program_penalty" not in base       # files made before the field stay valid
    assert settings_fingerprint(SegmentConfig(same_program_penalty=0.0)) == base
    assert settings_fingerprint(SegmentConfig(same_program_penalty=25.0)) != base


@pytest.mark.parametrize("value", [-1.0, math.nan, math.inf, "10", True])
def test_bad_penalty_is_a_one_line_error(value):
    with pytest.raises(ConfigError, match="same_program_penalty") as err:
        SegmentConfig(same_program_penalty=value)
    assert "\n" not in str(err.value)


def test_the_penalty_needs_the_programs():
    d, R = small_demo(0)
    cfg = SegmentConfig(min_segment_steps=2, same_program_penalty=5.0)
    with pytest.raises(ValueError, match="motor program"):
        segment_demo(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own)


def test_cli_passes_the_penalty_and_refuses_a_negative_one(tmp_path):
    lib = write_library(tmp_path)
    write_table(planted_table([60, 50], "AB"), tmp_path / "run" / "features" / "d.parquet")
    res = CliRunner().invoke(main, ["segment", str(tmp_path / "run"), "--abstractions",
                                    str(lib), "--same-program-penalty", "-3"])
    assert res.exit_code != 0 and res.output.count("\n") == 1
    assert "same_program_penalty" in res.output
    res = CliRunner().invoke(main, ["segment", str(tmp_path / "run"), "--abstractions",
                                    str(lib), "--same-program-penalty", "40"])
    assert res.exit_code == 0, res.output
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert manifest["stages"]["segment"]["config"]["same_program_penalty"] == 40.0

"""Small exact checks of evaluate's parts: distances, the actuator, the compared picks."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from sas_pipe.artifacts.correlation import correlations, spearman
from sas_pipe.closedloop.rollout import action_distance, path_distance
from sas_pipe.errors import ConfigError, SasPipeError
from sas_pipe.evaluate.config import EvaluateConfig
from sas_pipe.evaluate.stage import EvaluateError, check_spaces, compared
from sas_pipe.robot.spangle.actuate import Actuator
from sas_pipe.robot.spangle.constants import (
    ARM_VELOCITY_LIMIT_RAD_S,
    BASE_SPEED_LIMIT_M_S,
    BASE_TURN_LIMIT_RAD_S,
    GRIPPER_OPENING_LIMITS_M,
    GRIPPER_SERVO_GAIN_PER_S,
    GRIPPER_VELOCITY_LIMIT_M_S,
)


def test_path_distance_is_the_mean_nearest_point_distance():
    demo = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    executed = np.array([[0.0, 1.0], [2.0, 0.5], [1.0, 0.0]])
    assert path_distance(executed, demo) == pytest.approx((1.0 + 0.5 + 0.0) / 3)
    assert path_distance(demo, demo) == 0.0


def test_action_distance_is_range_normalised_rms_over_common_steps():
    lo, hi = np.array([-1.0, -2.0]), np.array([1.0, 2.0])
    ex = np.array([[0.0, 0.0], [1.0, 4.0], [9.0, 9.0]])     # the third step has no partner
    de = np.array([[0.0, 0.0], [0.0, 0.0]])
    expect = np.sqrt(np.mean(np.array([0, 0, 0.5, 1.0]) ** 2))
    assert action_distance(ex, de, lo, hi) == pytest.approx(expect)


def test_actuator_integrates_increments_within_the_limits_and_holds_the_rest():
    nav = Actuator("navigation", held_gripper_setpoint_m=0.0)
    assert nav.increments
    m = np.array([0.4, -0.2])
    level = nav.next_levels(m, np.array([0.3, np.nan]))   # NaN: no change
    assert level.tolist() == [BASE_SPEED_LIMIT_M_S, -0.2]
    cmd = nav.command(level, gripper_opening_m=0.0)
    assert cmd.speed_m_s == BASE_SPEED_LIMIT_M_S and cmd.turn_rad_s == -0.2
    assert np.all(cmd.arm_rad_s == 0.0) and cmd.gripper_m_s == 0.0
    # grasped_arm holds the gripper's set-point (0: shut): against a hub at 3 cm it squeezes
    arm = Actuator("grasped_arm", held_gripper_setpoint_m=0.0)
    cmd = arm.command(arm.next_levels(np.array([-0.9, 0.1, 0.0]), np.array([-0.5, 0.1, 0.3])),
                      gripper_opening_m=0.03)
    assert cmd.arm_rad_s.tolist() == pytest.approx(
        [-ARM_VELOCITY_LIMIT_RAD_S["shoulder_yaw"], 0.2, 0.3, 0.0])
    assert cmd.gripper_m_s == -GRIPPER_VELOCITY_LIMIT_M_S and cmd.speed_m_s == 0.0
    # the arm's gripper level is an opening set-point in [0, 0.08], made a rate by the servo
    full = Actuator("arm")
    level = full.next_levels(np.array([0, 0, 0, 0.5, 0.07]), np.array([0, 0, 0, 0, 0.05]))
    assert level[4] == GRIPPER_OPENING_LIMITS_M[1]
    cmd = full.command(level, gripper_opening_m=0.075)
    assert cmd.arm_rad_s[3] == 0.5 and cmd.gripper_setpoint_m == 0.08
    assert cmd.gripper_m_s == pytest.approx(GRIPPER_SERVO_GAIN_PER_S * 0.005)
    with pytest.raises(SasPipeError, match="cannot drive motor program 'legs'"):
        Actuator("legs")


def test_actuator_takes_levels_from_an_absolute_command_fit():
    nav = Actuator("navigation", ["m.navigation.speed", "m.navigation.turn"])
    assert not nav.increments
    assert nav.next_levels(np.array([0.4, 0.0]), np.array([0.1, -9.0])).tolist() == [
        0.1, -BASE_TURN_LIMIT_RAD_S]
    with pytest.raises(SasPipeError, match="must output a.navigation.speed"):
        Actuator("navigation", ["m.navigation.speed"])


def test_actuator_levels_are_np_clip_of_the_sum_to_the_bit():
    """next_levels works value by value: the bits of np.clip(m + nan_to_num(u), lo, hi) (or
    of u, absolute), NaNs, infinities, -0.0 and the limits themselves included."""
    rng = np.random.default_rng(7)
    special = [np.nan, np.inf, -np.inf, -0.0, 0.0, np.finfo(float).max, 5e-324]
    for motor, absolute in (("arm", False), ("arm", True), ("navigation", False)):
        act = Actuator(motor, ([f"m.arm.{n}" for n in ("q0", "q1", "q2", "wrist", "gripper")]
                               if absolute else None))
        for _ in range(400):
            m, u = (rng.normal(size=len(act.lo)) * rng.choice([0.01, 1.0, 10.0])
                    for _ in range(2))
            for v in (m, u):
                hit = rng.random(len(v)) < 0.2
                v[hit] = rng.choice(special, hit.sum())
            if rng.random() < 0.2:
                m = np.where(rng.random(len(m)) < 0.5, act.lo, act.hi)
            u = -m if rng.random() < 0.1 else u
            with np.errstate(over="ignore", invalid="ignore"):
                raw = np.nan_to_num(u, nan=0.0)
                want = np.clip(m + raw if act.increments else raw, act.lo, act.hi)
            got = act.next_levels(m, u)
            assert got.dtype == want.dtype and got.tobytes() == want.tobytes(), (m, u)


def test_demonstrated_levels_and_changes_replay_the_log_from_its_start():
    """DemoTrack.actions runs the motor program over every command from step 0, so the level
    in force at a later segment's first step is the last command before it."""
    from sas_pipe.closedloop.demotrack import DemoTrack
    from sas_pipe.programs.program import as_message
    from sas_pipe.robot.registry import ROBOTS
    from sas_pipe.robot.spangle.constants import TOPIC_ARM_COMMAND, TOPIC_CMD_VEL

    speeds = [0.1, 0.3, 0.3, -0.2]
    twists = [as_message({"linear": {"x": v, "y": 0.0, "z": 0.0},
                          "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}) for v in speeds]
    n = len(speeds)
    track = DemoTrack(np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3)),
                      {TOPIC_CMD_VEL: twists, TOPIC_ARM_COMMAND: [None] * n}, ROBOTS["spangle"])
    cols, got = track.actions("navigation", 2, 3, ["m.navigation.speed", "a.navigation.speed"])
    assert cols == ["m.navigation.speed", "a.navigation.speed"]
    np.testing.assert_allclose(got, [[0.3, 0.0], [0.3, -0.5]])
    cols, got = track.actions("navigation", 0, 1)    # default: the changes a
    assert cols == ["a.navigation.speed", "a.navigation.turn"]
    np.testing.assert_allclose(got, [[0.1, 0.0], [0.2, 0.0]])


def test_compared_picks_chosen_runner_up_and_worst_eligible():
    sel = pl.DataFrame({"segment": ["a"] * 5 + ["b"] * 2,
                        "abstraction": ["P", "Q", "R", "S", "T", "P", "Q"],
                        "eligible": [True, True, True, False, True, True, False],
                        "rank": [2, 1, 4, None, 3, 1, None],
                        "selected": [False, True, False, False, False, True, False]})
    assert compared(sel, "a") == [("chosen", "Q", 1), ("runner_up", "P", 2), ("worst", "R", 4)]
    # chosen is select's `selected` (the most compact of the equivalent set), not rank 1: the
    # runner-up is then the best-ranked other space
    compact = sel.with_columns(selected=pl.Series([True, False, False, False, False, True,
                                                   False]))
    assert compared(compact, "a") == [("runner_up", "Q", 1), ("chosen", "P", 2),
                                      ("worst", "R", 4)]
    worst_chosen = sel.with_columns(selected=pl.Series([False, False, True, False, False,
                                                        True, False]))
    assert compared(worst_chosen, "a") == [("runner_up", "Q", 1), ("worst", "T", 3),
                                           ("chosen", "R", 4)]
    assert compared(sel, "b") == [("chosen", "P", 1)]
    assert compared(sel, "c") == []
    # --spaces: every eligible space in rank order, roles kept; names; mixes
    assert compared(sel, "a", ["all"]) == [("chosen", "Q", 1), ("runner_up", "P", 2),
                                           ("other", "T", 3), ("worst", "R", 4)]
    assert compared(sel, "a", ["worst", "T"]) == [("other", "T", 3), ("worst", "R", 4)]
    assert compared(sel, "a", ["S"]) == []           # not eligible: not run
    assert compared(sel, "b", ["runner_up"]) == []
    check_spaces(sel, ["all", "chosen", "S"])
    with pytest.raises(EvaluateError, match="unknown space 'Nope'"):
        check_spaces(sel, ["chosen", "Nope"])
    with pytest.raises(ConfigError, match="spaces"):
        EvaluateConfig(spaces=())


def test_spearman_of_minus_score_against_success_by_hand():
    # scores 1 < 2 < 3 < 4 (lower is better), success 0.9, 0.5, 0.5, 0.1: ranks of -score
    # 4, 3, 2, 1; of success 4, 2.5, 2.5, 1 -> Pearson of those ranks
    rho, _ = spearman(np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.9, 0.5, 0.5, 0.1]))
    x, y = np.array([4, 3, 2, 1.0]), np.array([4, 2.5, 2.5, 1])
    assert rho == pytest.approx(np.corrcoef(x, y)[0, 1])
    assert np.isnan(spearman(np.array([1.0, 2.0, 3.0]), np.array([0.5, 0.5, 0.5]))[0])
    assert np.isnan(spearman(np.array([1.0, 2.0]), np.array([0.0, 1.0]))[0])


def test_correlations_per_segment_and_criterion():
    sel = pl.DataFrame({"segment": ["a"] * 4, "abstraction": ["P", "Q", "R", "S"],
                        "e_value": [1.0, 2.0, 3.0, 4.0], "heldout": [4.0, 3.0, 2.0, 1.0],
                        "bic": [1.0, 1.0, 1.0, 1.0], "e_policy": [1.0, 2.0, 3.0, 4.0],
                        "heldout_policy": [1.0, 2.0, 3.0, 4.0]})
    rows = []
    for name, wins in (("P", 3), ("Q", 2), ("R", 1), ("S", 0)):
        for k in range(3):
            rows.append({"segment": "a", "segment_index": 0, "abstraction": name,
                         "role": "other", "heldout": True, "success": k < wins})
    rows.append({"segment": "a", "segment_index": 0, "abstraction": "demonstration",
                 "role": "replay", "heldout": True, "success": False})   # not a space
    c = {r["criterion"]: r for r in correlations(pl.DataFrame(rows), sel).iter_rows(
        named=True)}
    assert c["paper"]["spearman"] == pytest.approx(1.0)
    assert c["heldout"]["spearman"] == pytest.approx(-1.0)
    assert np.isnan(c["bic"]["spearman"]) and c["paper"]["n_spaces"] == 4


@pytest.mark.parametrize("field,value", [("heldout_demos", -1), ("heldout_demos", 1.5),
                                         ("heldout_seed", -3), ("horizon_factor", 0.0)])
def test_config_rejects_bad_values(field, value):
    with pytest.raises(ConfigError, match=field):
        EvaluateConfig(**{field: value})


def test_start_states_come_from_logs_the_selection_did_not_fit(run_dir, tmp_path):
    """A log whose feature table was not in the selection's input list is held out; the fit's
    own log is not (unless named with --demos, and then it is marked in-fit)."""
    import shutil

    from sas_pipe.closedloop.heldout import start_logs
    from sas_pipe.engine import EngineConfig

    run = tmp_path / "run"
    (run / "logs").mkdir(parents=True)
    src = run_dir / "logs" / "demo-000000.mcap"
    shutil.copy(src, run / "logs" / "demo-000000.mcap")
    shutil.copy(src, run / "logs" / "spare.mcap")
    fit_ids = {"demo-000000"}
    got = start_logs(run, 1, None, EngineConfig(progress=False), None,
                     fit_ids)
    assert got == [(run / "logs" / "spare.mcap", True)]
    got = start_logs(run, 1, None, EngineConfig(progress=False),
                     ["demo-000000"], fit_ids)
    assert got == [(run / "logs" / "demo-000000.mcap", False)]
    got = start_logs(run, 0, None, EngineConfig(progress=False), None,
                     fit_ids)
    assert got == [(run / "logs" / "spare.mcap", True)]
    assert not (run / "evaluate").exists()    # nothing had to be recorded


def test_a_stored_rollouts_key_covers_the_record_code_it_runs(monkeypatch):
    """Restore and observe are record's: a change there must make stored rollouts stale."""
    from pathlib import Path

    from sas_pipe.evaluate import tasks as stage

    names = {str(p.relative_to(Path(stage.__file__).parent.parent))
             for p in stage.rollout_sources()}
    for module in ("robot/spangle/episode.py", "robot/spangle/world.py", "robot/spangle/sensors.py",
                   "robot/spangle/mcap_log.py", "programs/step.py", "logs/writer.py",
                   "closedloop/rollout.py", "robot/spangle/goals.py", "model/basis.py"):
        assert module in names, module
    assert "evaluate/stage.py" not in names and "record/cli.py" not in names
    before = stage.code_digest()
    episode = Path(stage.__file__).parent.parent / "robot" / "spangle" / "episode.py"
    real_read = Path.read_bytes
    monkeypatch.setattr(Path, "read_bytes", lambda p: real_read(p) + (b"#" if p == episode
                                                                       else b""))
    stage.code_digest.cache_clear()
    try:
        assert stage.code_digest() != before
    finally:
        monkeypatch.undo()
        stage.code_digest.cache_clear()
    assert stage.code_digest() == before


def test_a_heldout_seed_names_the_starts_whatever_else_is_held_out(tmp_path, monkeypatch):
    """--heldout-seed S --heldout N: the first N successful demonstrations from seed S on, not
    the held-out logs an earlier evaluate left (it took those first, so a test set asked by
    seed could silently be the validation set)."""
    from sas_pipe.closedloop import heldout
    from sas_pipe.engine import EngineConfig

    run = tmp_path / "run"
    old = run / "evaluate" / "logs"
    old.mkdir(parents=True)
    for seed in (20, 21):                        # an earlier evaluate's starts
        (old / f"demo-{seed:06d}.mcap").write_bytes(b"")
    asked = []

    def fake_record(run_dir, n, first, engine):
        asked.append((n, first))
        return [old / f"demo-{first + i:06d}.mcap" for i in range(n)]

    monkeypatch.setattr(heldout, "record_heldout", fake_record)
    monkeypatch.setattr(heldout, "logs_by_id", lambda d: {
        p.stem: p for p in sorted(old.glob("*.mcap"))})
    got = heldout.start_logs(run, 2, 1000, EngineConfig(progress=False), None, set())
    assert asked == [(2, 1000)]
    assert got == [(old / "demo-001000.mcap", True), (old / "demo-001001.mcap", True)]

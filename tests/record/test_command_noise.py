"""RecordConfig.command_noise_frac (DART): white noise on the commands of the controller the
demonstrator runs, and nothing else; the turn rolls on when a perturbed grasp slips."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.errors import ConfigError
from sas_pipe.record.config import RecordConfig
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.demonstrator import DRIVES, Command
from sas_pipe.robot.spangle.episode import Episode
from sas_pipe.robot.spangle.robot import ARM_DOF

ARM_LIMITS = np.array([SC.ARM_VELOCITY_LIMIT_RAD_S[n] for n in ARM_DOF])


@pytest.fixture(scope="module")
def noisy():
    ep = Episode(3, RecordConfig(command_noise_frac=0.05, cameras=False))
    yield ep
    ep.close()


def _command(segment: str) -> Command:
    return Command(SC.SEGMENTS.index(segment), 0.1, 0.2, np.full(4, 0.3), 0.01, np.zeros(4), 0.0)


@pytest.mark.parametrize("segment", SC.SEGMENTS)
def test_only_the_running_controller_is_perturbed(noisy, segment):
    cmd = _command(segment)
    noisy.perturb(cmd)
    base_moved = (cmd.speed_m_s, cmd.turn_rad_s) != (0.1, 0.2)
    arm_moved = not np.array_equal(cmd.arm_rad_s, np.full(4, 0.3))
    assert base_moved == (DRIVES[segment] == "base")
    assert arm_moved == (DRIVES[segment] == "arm")
    assert cmd.gripper_m_s == 0.01          # never the gripper


def test_the_noise_has_the_configured_std_per_command_limit(noisy):
    base, arm = [], []
    for _ in range(4000):
        b, a = _command("push"), _command("grasp")
        noisy.perturb(b)
        noisy.perturb(a)
        base.append(((b.speed_m_s - 0.1) / SC.BASE_SPEED_LIMIT_M_S,
                     (b.turn_rad_s - 0.2) / SC.BASE_TURN_LIMIT_RAD_S))
        arm.append((a.arm_rad_s - 0.3) / ARM_LIMITS)
    for draws in (np.array(base), np.array(arm)):
        np.testing.assert_allclose(draws.std(axis=0), 0.05, rtol=0.06)
        np.testing.assert_allclose(draws.mean(axis=0), 0.0, atol=0.005)
        assert abs(np.corrcoef(draws[1:, 0], draws[:-1, 0])[0, 1]) < 0.06   # white


def test_arm_commands_stay_within_the_joint_velocity_limits(noisy):
    cmd = _command("reposition")
    cmd.arm_rad_s = ARM_LIMITS.copy()
    for _ in range(50):
        noisy.perturb(cmd)
        assert np.all(np.abs(cmd.arm_rad_s) <= ARM_LIMITS)


def test_zero_turns_it_off_and_the_world_and_sensor_noise_do_not_depend_on_it():
    quiet, noisy = (Episode(5, RecordConfig(command_noise_frac=f, cameras=False))
                    for f in (0.0, 0.1))
    try:
        assert RecordConfig().command_noise_frac == 0.02   # the default (docs/record.md)
        assert quiet.layout == noisy.layout and quiet.start == noisy.start
        assert quiet.noise_rng.bit_generator.state == noisy.noise_rng.bit_generator.state
        cmd = _command("approach")
        quiet.perturb(cmd)
        assert (cmd.speed_m_s, cmd.turn_rad_s) == (0.1, 0.2)
    finally:
        quiet.close()
        noisy.close()


def test_a_seed_gives_the_same_perturbed_commands():
    runs = []
    for _ in range(2):
        ep = Episode(7, RecordConfig(command_noise_frac=0.05, cameras=False))
        cmds = []
        for step in range(30):
            cmd = ep.demo.step(step)
            ep.perturb(cmd)
            cmds.append((cmd.speed_m_s, cmd.turn_rad_s))
            ep.robot.command_base(cmd.speed_m_s, cmd.turn_rad_s)
            ep.physics(ep.cfg.substeps)
        runs.append(cmds)
        ep.close()
    assert runs[0] == runs[1]


def test_the_turn_rolls_on_while_the_latch_holds():
    """Seed 10 with 2 % noise: the grasp closes a little off the hub's axis, the fingers slip
    more than TURN_EXTRA_RAD, and the wrist reaches its first set-point with the latch still
    closed (measured: twice). The turn then aims further, on that sensed event, and the latch
    releases; without the roll-on this seed failed in turn."""
    ep = Episode(10, RecordConfig(command_noise_frac=0.02, cameras=False))
    try:
        assert ep.run(), ep.demo.failure
        turn = [t for t in ep.demo.transitions if t.segment == "turn"]
        assert [t.after for t in turn][-1] == "end" and turn[-1].event == "latch_released"
        rolls = [t for t in turn if t.after == "turn"]
        assert rolls and all(t.event == "distance" and "still latched" in t.detail
                             for t in rolls)
    finally:
        ep.close()


@pytest.mark.parametrize("field", ["command_noise_frac", "gripper_noise_frac"])
@pytest.mark.parametrize("bad", [-0.01, 0.6, "0.1", True])
def test_a_bad_noise_level_is_refused(field, bad):
    with pytest.raises(ConfigError, match=field):
        RecordConfig(**{field: bad})


def test_without_gripper_noise_the_arm_draws_are_the_earlier_ones():
    """gripper_noise_frac = 0 (the default) draws nothing for the gripper: each arm command
    takes exactly 4 draws of the command generator, as before the option existed, so the
    default's logs are unchanged."""
    ep = Episode(4, RecordConfig(command_noise_frac=0.02, cameras=False))
    try:
        twin = np.random.Generator(type(ep.command_rng.bit_generator)())
        twin.bit_generator.state = ep.command_rng.bit_generator.state
        for _ in range(5):
            cmd = _command("grasp")
            ep.perturb(cmd)
            expected = np.clip(0.3 + twin.normal(0.0, 0.02, 4) * ARM_LIMITS, -ARM_LIMITS,
                               ARM_LIMITS)
            np.testing.assert_array_equal(cmd.arm_rad_s, expected)
            assert cmd.gripper_target_m == 0.0
    finally:
        ep.close()


def test_gripper_noise_perturbs_the_set_point_in_the_arm_segments_only():
    """gripper_noise_frac (off by default): the set-point gets noise of that fraction of the
    opening range in grasp, turn and reposition, clipped to the range, and the servo's rate is
    the servo law's for the new set-point; the base's segments and the default are untouched."""
    assert RecordConfig().gripper_noise_frac == 0.0
    ep = Episode(3, RecordConfig(command_noise_frac=0.02, gripper_noise_frac=0.05,
                                 cameras=False))
    try:
        lo, hi = SC.GRIPPER_OPENING_LIMITS_M
        opening = ep.robot.gripper_opening()
        draws = []
        for _ in range(3000):
            cmd = Command(SC.SEGMENTS.index("grasp"), 0.0, 0.0, np.zeros(4), 0.0, np.zeros(4),
                          0.04)
            ep.perturb(cmd)
            assert lo <= cmd.gripper_target_m <= hi
            expected = np.clip(SC.GRIPPER_SERVO_GAIN_PER_S * (cmd.gripper_target_m - opening),
                               -SC.GRIPPER_VELOCITY_LIMIT_M_S, SC.GRIPPER_VELOCITY_LIMIT_M_S)
            assert cmd.gripper_m_s == pytest.approx(expected, abs=1e-12)
            draws.append((cmd.gripper_target_m - 0.04) / (hi - lo))
        assert np.std(draws) == pytest.approx(0.05, rel=0.06)
        cmd = Command(SC.SEGMENTS.index("push"), 0.0, 0.0, np.zeros(4), 0.01, np.zeros(4), 0.04)
        ep.perturb(cmd)
        assert (cmd.gripper_target_m, cmd.gripper_m_s) == (0.04, 0.01)
        closed = Command(SC.SEGMENTS.index("turn"), 0.0, 0.0, np.zeros(4), 0.0, np.zeros(4), lo)
        for _ in range(200):
            ep.perturb(closed)
            assert closed.gripper_target_m >= lo
    finally:
        ep.close()

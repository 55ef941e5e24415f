"""The closed loop's robot (Episode(rays_skip_robot=True): a collision mask with which the rays
skip the robot's links untested) against the recorder's (the rays test its links and drop their
hits): the same ray hits, the same sonar ranges, contacts and beam, and the same simulation,
from saved segment starts of the suite's seed-0 recording (constants.py, "collision groups")."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.closedloop.startstate import read_demo_log
from sas_pipe.record.config import RecordConfig
from sas_pipe.robot.spangle.constants import RAY_MASK, SONAR_COUNT, SONAR_MAX_RANGE_M
from sas_pipe.robot.spangle.episode import Episode
from sas_pipe.robot.spangle.sensors import SONAR_HEIGHT_M, SONAR_RANGE_MIN_M, sonar_ranges

SEGMENTS = ("approach", "grasp", "push")   # open room; the gripper at the handle; the door pushed


@pytest.fixture(scope="module")
def log(recorded_logs):
    return read_demo_log(recorded_logs / "demo-000000.mcap")


def _restored(log, segment: str, skip: bool) -> Episode:
    ep = Episode(log.seed, log.record_config(), rays_skip_robot=skip)
    bullet, snapshot = log.states[segment]
    ep.restore(bullet, snapshot)   # the demonstrator's controller too: it drives both below
    return ep


def _demonstrator_step(ep: Episode) -> None:
    """One control step of the demonstrator's own commands (no command noise), as the
    recorder sends them."""
    cmd = ep.demo.step(ep.step_count)
    ep.robot.command_base(cmd.speed_m_s, cmd.turn_rad_s)
    ep.robot.command_arm(cmd.arm_rad_s, cmd.gripper_m_s)
    ep.advance()
    ep.step_count += 1


def _sonar_rays(ep: Episode) -> tuple:
    """Every sonar ray's raw hit (object, link, fraction, position, normal), as read() casts."""
    pos, rot = ep.robot.link_matrix("base_link")
    origin = pos + rot[:, 2] * SONAR_HEIGHT_M
    d = ep.sonar.dirs.reshape(-1, 2)
    ends = origin + (d[:, :1] * rot[:, 0] + d[:, 1:] * rot[:, 1]) * SONAR_MAX_RANGE_M
    return ep.p.rayTestBatch([origin.tolist()] * len(ends), ends.tolist(),
                             collisionFilterMask=RAY_MASK)


@pytest.mark.parametrize("segment", SEGMENTS)
def test_rays_and_simulation_are_the_recorders(log, segment):
    recorder, closed_loop = _restored(log, segment, False), _restored(log, segment, True)
    try:
        for step in range(8):   # 8 control steps of the demonstrator, 96 physics steps
            eps = (recorder, closed_loop)
            rays = [_sonar_rays(ep) for ep in eps]
            assert rays[0] == rays[1], (segment, step)
            assert any(h[0] >= 0 for h in rays[0])   # the walls echo
            sonar = [ep.sonar.read() for ep in eps]   # the same noise draws: bit for bit
            assert sonar[0].tobytes() == sonar[1].tobytes(), (segment, step)
            assert recorder.contacts.read() == closed_loop.contacts.read(), (segment, step)
            joints = [np.concatenate(ep.robot.joint_states()) for ep in eps]
            assert joints[0].tobytes() == joints[1].tobytes(), (segment, step)
            assert recorder.world.door_angle() == closed_loop.world.door_angle()
            for ep in eps:
                _demonstrator_step(ep)
    finally:
        recorder.close()
        closed_loop.close()


def test_rays_skip_only_the_robot(log):
    """A ray down through the robot meets the floor in either world, and a ray from the base
    into the door meets the door in both."""
    eps = [_restored(log, "grasp", skip) for skip in (False, True)]
    try:
        hits = []
        for ep in eps:
            base = np.asarray(ep.robot.base_pose()[0])
            door = np.asarray(ep.world.panel_centre_pose()[0])
            up = base + [0.0, 0.0, 0.6]
            down = ep.p.rayTestBatch([up.tolist()], [(base - [0.0, 0.0, 0.2]).tolist()],
                                     collisionFilterMask=RAY_MASK)[0]
            assert down[0] == ep.world.floor, down   # through the robot onto the floor
            ahead = ep.p.rayTestBatch([base.tolist()], [[door[0] + 1.0, door[1], door[2]]],
                                      collisionFilterMask=RAY_MASK)[0]
            hits.append((down, ahead))
        assert hits[0] == hits[1]
        assert hits[0][1][0] == eps[0].world.door   # the door panel echoes
    finally:
        for ep in eps:
            ep.close()


def _numpy_ranges(hits, cfg, z: np.ndarray) -> np.ndarray:
    """SonarRing.read's readings as its array expressions computed them before sonar_ranges."""
    frac = np.array([h[2] if h[0] >= 0 else np.inf for h in hits])
    true = (frac * SONAR_MAX_RANGE_M).reshape(SONAR_COUNT, -1).min(axis=1)
    sigma = cfg.sonar_noise_m + cfg.sonar_noise_frac * np.where(np.isfinite(true), true, 0.0)
    noisy = true + z * sigma
    noisy = np.where(np.isfinite(true), np.clip(noisy, SONAR_RANGE_MIN_M, None), np.inf)
    return np.where(noisy > SONAR_MAX_RANGE_M, np.inf, noisy)


def test_sonar_ranges_are_the_array_expressions_bit_for_bit(log):
    """On the real hits of three segment starts, and on made-up hits that reach every branch
    (misses, whole cones silent, ranges clipped up to the minimum and noised past the maximum),
    with the default noise and a large one."""
    real = []
    for segment in SEGMENTS:
        ep = _restored(log, segment, True)
        try:
            real.append(_sonar_rays(ep))
        finally:
            ep.close()
    rng = np.random.default_rng(5)
    n = RecordConfig().sonar_rays_per_cone
    made = []
    for _ in range(20):
        frac = rng.choice([0.0, 1e-4, 0.003, 0.5, 0.98, 0.999, 1.0], SONAR_COUNT * n)
        frac = np.where(rng.random(frac.shape) < 0.5, frac, rng.random(frac.shape))
        hit = rng.random(frac.shape) < 0.7
        hit[:n] = False                     # the first cone hears nothing
        made.append([(1 if h else -1, -1, float(f) if h else 1.0, (0.0,) * 3, (0.0,) * 3)
                     for h, f in zip(hit, frac)])
    branches = set()
    for cfg in (RecordConfig(), RecordConfig(sonar_noise_m=0.2, sonar_noise_frac=0.2)):
        for hits in real + made:
            z = rng.normal(0.0, 1.0, SONAR_COUNT)
            fast, reference = sonar_ranges(hits, cfg, z), _numpy_ranges(hits, cfg, z)
            assert fast.dtype == reference.dtype and fast.shape == (SONAR_COUNT,)
            assert fast.tobytes() == reference.tobytes()
            branches |= {"inf" if np.isinf(r) else "min" if r == SONAR_RANGE_MIN_M else "range"
                         for r in fast}
    assert branches == {"inf", "min", "range"}


def test_sonar_read_casts_the_array_expressions_rays(log):
    """SonarRing.read's rays (their ends computed in place) are `_sonar_rays`', the array
    expressions' ends, to the bit: its readings are sonar_ranges of those hits with the same
    noise draws, over a few control steps of each segment start."""
    for segment in SEGMENTS:
        ep = _restored(log, segment, True)
        try:
            for _ in range(3):
                hits = _sonar_rays(ep)
                state = ep.sonar.rng.bit_generator.state
                z = ep.sonar.rng.normal(0.0, 1.0, SONAR_COUNT)
                ep.sonar.rng.bit_generator.state = state
                expected = sonar_ranges(hits, ep.cfg, z)
                assert ep.sonar.read().tobytes() == expected.tobytes(), segment
                pos, rot = ep.robot.link_matrix("base_link")
                d = ep.sonar.dirs.reshape(-1, 2)
                ends = (pos + rot[:, 2] * SONAR_HEIGHT_M
                        + (d[:, :1] * rot[:, 0] + d[:, 1:] * rot[:, 1]) * SONAR_MAX_RANGE_M)
                assert ep.sonar._ends.tobytes() == ends.tobytes(), segment
                _demonstrator_step(ep)
        finally:
            ep.close()

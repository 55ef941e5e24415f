"""Sensors against known geometry: sonar ranges to known walls, the beam, touch and contacts."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.record.config import RecordConfig
from sas_pipe.robot.spangle.episode import Episode
from sas_pipe.robot.spangle.sensors import sonar_directions
from sas_pipe.robot.spangle.world import (
    ROOM_BACK_M,
    ROOM_HALF_WIDTH_M,
    WALL_THICKNESS_M,
    WorldLayout,
)

# door far to the side, so the robot at the origin faces plain wall
LAYOUT = WorldLayout(wall_x_m=2.0, door_y_m=1.2, handle_height_m=0.6)
ARM_OUT = np.array([0.0, 0.3, -0.3, 0.0])


@pytest.fixture
def episode():
    ep = Episode(0, RecordConfig(cameras=False), layout=LAYOUT, start=(0.0, 0.0, 0.0))
    yield ep
    ep.close()


def test_sonar_reads_known_wall_distances(episode):
    cfg = episode.cfg
    expected = {0: LAYOUT.wall_x_m - WALL_THICKNESS_M / 2,     # ahead: the door wall
                6: ROOM_HALF_WIDTH_M - WALL_THICKNESS_M / 2,   # left (+y, counter-clockwise)
                12: ROOM_BACK_M - WALL_THICKNESS_M / 2,        # behind
                18: ROOM_HALF_WIDTH_M - WALL_THICKNESS_M / 2}  # right
    base_x = episode.robot.base_pose()[0][0]
    expected[0] -= base_x
    expected[12] += base_x
    reads = np.array([episode.sonar.read() for _ in range(30)])
    for i, dist in expected.items():
        sigma = cfg.sonar_noise_m + cfg.sonar_noise_frac * dist
        assert abs(reads[:, i].mean() - dist) < 3 * sigma / np.sqrt(30) + 0.005, i
        assert reads[:, i].std() == pytest.approx(sigma, rel=0.4)


def test_sonar_without_noise_is_exact_and_cone_sees_near_edges(episode):
    ep = Episode(0, RecordConfig(cameras=False, sonar_noise_m=0.0, sonar_noise_frac=0.0),
                 layout=LAYOUT, start=(0.0, 0.0, 0.0))
    try:
        base_x = ep.robot.base_pose()[0][0]
        r = ep.sonar.read()
        assert r[0] == pytest.approx(LAYOUT.wall_x_m - WALL_THICKNESS_M / 2 - base_x, abs=1e-3)
    finally:
        ep.close()
    d = sonar_directions(RecordConfig())
    assert d.shape == (24, 5, 2)
    np.testing.assert_allclose(d[6, 2], [0.0, 1.0], atol=1e-12)   # sonar 6 points left


def _arm_pose(ep, q, opening):
    r = ep.robot
    for name, val in zip(("shoulder_yaw", "shoulder_pitch", "elbow_pitch", "wrist_roll"), q):
        ep.p.resetJointState(r.body, r.joint[name], val)
    for name in ("finger_left", "finger_right"):
        ep.p.resetJointState(r.body, r.joint[name], opening / 2)
    r.command_arm(np.zeros(4), 0.0)


def _between_fingers(ep) -> np.ndarray:
    (pl, rl), (pr, _) = (ep.robot.link_matrix("finger_left_link"),
                         ep.robot.link_matrix("finger_right_link"))
    return (pl + pr) / 2 + rl[:, 0] * 0.03


def _static_box(ep, centre, half):
    col = ep.p.createCollisionShape(ep.p.GEOM_BOX, halfExtents=half)
    return ep.p.createMultiBody(0.0, col, -1, centre.tolist())


def test_beam_fires_with_object_between_open_fingers(episode):
    _arm_pose(episode, ARM_OUT, 0.07)
    episode.physics(1)
    assert not episode.contacts.read().gripper_beam
    box = _static_box(episode, _between_fingers(episode), [0.01, 0.01, 0.01])
    episode.physics(1)
    reading = episode.contacts.read()
    assert reading.gripper_beam and not reading.gripper_touch   # 2 cm object, 7 cm gap
    episode.p.removeBody(box)
    episode.physics(1)
    assert not episode.contacts.read().gripper_beam


def test_touch_and_finger_contacts_fire_when_closing_on_an_object(episode):
    _arm_pose(episode, ARM_OUT, 0.07)
    episode.physics(1)
    _static_box(episode, _between_fingers(episode), [0.015, 0.015, 0.015])
    before = episode.contacts.read()
    assert not before.gripper_touch and not any(before.in_contact)
    for _ in range(30):                       # close at the gripper's speed limit
        episode.robot.command_arm(np.zeros(4), -0.05)
        episode.physics(12)
    after = episode.contacts.read()
    assert after.gripper_touch and after.gripper_beam
    names = ("upper_arm", "forearm", "wrist", "finger_left", "finger_right")
    force = dict(zip(names, after.normal_force_n))
    assert force["finger_left"] > 1.0 and force["finger_right"] > 1.0
    assert episode.robot.gripper_opening() == pytest.approx(0.03, abs=0.004)


def test_arm_contact_sensor_fires_on_the_forearm(episode):
    _arm_pose(episode, ARM_OUT, 0.0)
    episode.physics(1)
    pos, rot = episode.robot.link_matrix("forearm")
    # a block just above the forearm's middle; lifting the arm presses into it
    _static_box(episode, pos + rot[:, 0] * 0.11 + np.array([0, 0, 0.045]), [0.03, 0.05, 0.02])
    for _ in range(20):
        episode.robot.command_arm(np.array([0.0, 0.3, 0.0, 0.0]), 0.0)
        episode.physics(12)
    reading = episode.contacts.read()
    assert reading.in_contact[1] and reading.normal_force_n[1] > 0.5
    assert not reading.gripper_touch

"""The latch: shut when pushed or driven into; the handle turned pi/4 stays turned, then the door
opens when pushed. All forces here are physical (external forces, the robot's wheels)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sas_pipe.record.config import RecordConfig
from sas_pipe.robot.spangle.episode import Episode
from sas_pipe.robot.spangle.world import DOOR_WIDTH_M, HANDLE_UNLATCH_RAD, WorldLayout

LAYOUT = WorldLayout(wall_x_m=1.5, door_y_m=0.0, handle_height_m=0.6)


@pytest.fixture
def episode():
    # the robot faces the door's centre, 0.9 m away
    ep = Episode(0, RecordConfig(cameras=False), layout=LAYOUT, start=(0.6, 0.0, 0.0))
    yield ep
    ep.close()


def _push_panel(ep, force_n: float, seconds: float) -> None:
    """Push the panel near its free edge, along +x (the opening direction when shut)."""
    w = ep.world
    for _ in range(int(seconds * ep.cfg.physics_rate_hz)):
        pos, orn = w.p.getLinkState(w.door, w.panel_link)[:2]
        rot = np.array(w.p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        # push at 0.7 m from the hinge, perpendicular to the panel, at handle height
        point = np.asarray(pos) + rot @ np.array([0.0, -0.7 + DOOR_WIDTH_M / 2, 0.0])
        normal = rot @ np.array([1.0, 0.0, 0.0])
        w.p.applyExternalForce(w.door, w.panel_link, (normal * force_n).tolist(),
                               point.tolist(), w.p.WORLD_FRAME)
        ep.physics(1)


def _turn_handle(ep, torque_nm: float, seconds: float) -> None:
    w = ep.world
    for _ in range(int(seconds * ep.cfg.physics_rate_hz)):
        orn = w.p.getLinkState(w.door, w.handle_link, computeForwardKinematics=True)[5]
        axis = np.array(w.p.getMatrixFromQuaternion(orn)).reshape(3, 3)[:, 0]
        w.p.applyExternalTorque(w.door, w.handle_link, (axis * torque_nm).tolist(),
                                w.p.WORLD_FRAME)
        ep.physics(1)


def test_latched_door_stays_shut_when_driven_into(episode):
    start_x = episode.robot.base_pose()[0][0]
    for _ in range(int(4.0 * episode.cfg.control_rate_hz)):
        episode.robot.command_base(0.3, 0.0)
        episode.physics(episode.cfg.substeps)
    assert episode.robot.base_pose()[0][0] > start_x + 0.15   # it got there and pushed
    contacts = episode.p.getContactPoints(bodyA=episode.robot.body, bodyB=episode.world.door)
    assert contacts and sum(c[9] for c in contacts) > 1.0     # and is pressing on the door
    assert episode.world.latched
    assert abs(episode.world.door_angle()) < 0.01


def test_latched_door_stays_shut_under_a_strong_push(episode):
    _push_panel(episode, 200.0, 1.0)
    assert episode.world.latched and abs(episode.world.door_angle()) < 0.01


def test_handle_part_turned_springs_back_and_door_stays_latched(episode):
    w = episode.world
    _turn_handle(episode, 0.2, 1.0)            # weaker than the return spring: no turn
    assert w.handle_angle() < 0.05
    steps = 0
    while w.handle_angle() < math.pi / 8:     # turn it halfway, then let go
        _turn_handle(episode, 0.6, 1.0 / episode.cfg.physics_rate_hz)
        steps += 1
        assert steps < 2000
    assert w.latched
    _turn_handle(episode, 0.0, 2.0)
    assert w.latched and w.handle_angle() < 0.05     # sprang back
    _push_panel(episode, 50.0, 1.0)
    assert abs(w.door_angle()) < 0.01


def test_handle_turned_quarter_pi_stays_turned_then_door_opens(episode):
    assert episode.world.latched
    _turn_handle(episode, 1.0, 1.5)
    assert not episode.world.latched
    _turn_handle(episode, 0.0, 2.0)            # let go: the ratchet holds it turned
    assert episode.world.handle_angle() == pytest.approx(HANDLE_UNLATCH_RAD, abs=0.03)
    assert abs(episode.world.door_angle()) < 0.01   # unlatched, but nothing pushed it yet
    _push_panel(episode, 30.0, 1.5)
    assert episode.world.door_angle() > 0.5
    assert episode.world.handle_angle() == pytest.approx(HANDLE_UNLATCH_RAD, abs=0.05)
    _push_panel(episode, 0.0, 1.0)
    opened = episode.world.door_angle()
    assert opened > 0.5 and opened < 1.9 + 1e-6     # hinge friction holds it where it went


def test_door_urdf_gets_the_layout_handle_height():
    from sas_pipe.robot.spangle.world import door_urdf_text
    text = door_urdf_text(WorldLayout(2.0, 0.0, 0.63))
    assert "0.630000" in text and "handle_joint" in text


def test_the_hub_is_on_the_traverse_line():
    """Approach, grasp, push and traverse share one line: the hub sits on the line the base
    drives through the doorway, in the layout and in the simulated door alike."""
    from sas_pipe.robot.spangle import task

    for layout in (WorldLayout(4.0, 0.0, 0.60), WorldLayout(4.1, -0.12, 0.57)):
        assert layout.hub_y_m == pytest.approx(task.traverse_line_y(layout), abs=1e-9)


def test_the_simulated_hub_is_where_the_layout_says(episode):
    from sas_pipe.robot.spangle import task

    hub = episode.world.handle_grasp_point(0.0)
    assert hub[1] == pytest.approx(episode.world.layout.hub_y_m, abs=1e-4)
    assert hub[1] == pytest.approx(task.traverse_line_y(episode.world.layout), abs=1e-4)

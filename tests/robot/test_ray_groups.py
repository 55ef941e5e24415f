"""The closed loop's robot (Episode(rays_skip_robot=True): a collision mask with which the rays
skip the robot's links untested) against the recorder's (the rays test its links and drop their
hits): the same ray hits, the same sonar ranges, contacts and beam, and the same simulation,
from saved segment starts of the suite's seed-0 recording (constants.py, "collision groups")."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.closedloop.startstate import read_demo_log
from sas_pipe.robot.spangle.constants import RAY_MASK, SONAR_MAX_RANGE_M
from sas_pipe.robot.spangle.episode import Episode
from sas_pipe.robot.spangle.sensors import SONAR_HEIGHT_M

SEGMENTS = ("approach", "grasp", "push")   # open room; the gripper at the handle; the door pushed


@pytest.fixture(scope="module")
def log(recorded_logs):
    return read_demo_log(recorded_logs / "demo-000000.mcap")


def _restored(log, segment: str, skip: bool) -> Episode:
    ep = Episode(log.seed, log.record_config(), rays_skip_robot=skip)
    bullet, snapshot = log.states[segment]
    ep.restore(bullet, snapshot)   # the demonstrator's controller too: it drives both below
    return ep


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
                cmd = ep.demo.step(ep.step_count)
                ep.robot.command_base(cmd.speed_m_s, cmd.turn_rad_s)
                ep.robot.command_arm(cmd.arm_rad_s, cmd.gripper_m_s)
                ep.advance()
                ep.step_count += 1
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

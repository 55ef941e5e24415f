"""A control step's camera and motor paths against the code they replace, to the bit: the
exposure jitter looked up per level (`exposure_table`, cv2.LUT) against the float frame, a
render's draws from the noise generator, the floor view from the pose's floats, the arm's six
motors in one command, and the handle's grasp point from the pose's floats."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from sas_pipe.robot.spangle.config import SpangleConfig
from sas_pipe.robot.spangle.episode import Episode
from sas_pipe.robot.spangle.sensors import exposure_table

GAINS = [0.0, -0.5, 0.5, 1.0, 1.0 + 1e-12, 1.0 - 1e-12, 1.3, 2.0, 255.0]


def _exposed_as_before(rgb: np.ndarray, gain: float) -> np.ndarray:
    """The float frame the exposure jitter was: (rgb * gain) clipped, truncated to uint8."""
    lit = rgb * gain
    return np.clip(lit, 0, 255, out=lit).astype(np.uint8)


def test_exposure_table_is_the_float_frame():
    rng = np.random.default_rng(0)
    levels = np.arange(256, dtype=np.uint8)
    for gain in GAINS + rng.normal(1.0, 0.02, 200).tolist():
        table = exposure_table(gain)
        assert table.dtype == np.uint8 and table.shape == (256,)
        assert table.tobytes() == _exposed_as_before(levels, gain).tobytes(), gain
        image = rng.integers(0, 256, (12, 16, 3), dtype=np.uint8)
        out = image.copy()
        cv2.LUT(out, table, dst=out)   # in place, as render applies it
        assert out.tobytes() == _exposed_as_before(image, gain).tobytes(), gain


def _render_as_before(camera, side: str) -> np.ndarray:
    """StereoCamera.render as it was: the gain drawn after the render, the float frames."""
    pos, rot = camera.optical_pose(side)
    view = camera.p.computeViewMatrix(pos.tolist(), (pos + rot[:, 2]).tolist(),
                                      (-rot[:, 1]).tolist())
    w, h = camera.pinhole.width_px, camera.pinhole.height_px
    _, _, rgba, _, _ = camera.p.getCameraImage(w, h, view, camera.proj, shadow=0,
                                               lightDirection=[0.4, 0.3, 1.0],
                                               renderer=camera.p.ER_TINY_RENDERER,
                                               flags=camera.p.ER_NO_SEGMENTATION_MASK)
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]
    if camera.cfg.camera_gain_noise > 0:
        rgb = _exposed_as_before(rgb, 1.0 + camera.rng.normal(0.0, camera.cfg.camera_gain_noise))
    if camera.cfg.camera_noise_levels > 0:
        noise = camera.rng.normal(0.0, camera.cfg.camera_noise_levels, rgb.shape)
        noise += rgb
        rgb = np.clip(noise, 0, 255, out=noise).astype(np.uint8)
    return rgb


def _floor_start_x_as_before(camera) -> float:
    corners = camera._corner_rays
    xs = []
    for side in ("left", "right"):
        pos, rot = camera.optical_pose(side)
        rays = corners @ rot.T
        if np.any(rays[:, 0] <= 0.0):
            return -np.inf
        xs += [pos[0] + ray[0] * (-pos[2] / ray[2]) for ray in rays if ray[2] < -1e-9]
    return float(min(xs)) - 0.05 if xs else np.inf


@pytest.fixture(scope="module")
def episode():
    ep = Episode(5, SpangleConfig(image_width_px=40, image_height_px=30))
    yield ep
    ep.close()


@pytest.mark.parametrize("noise_levels", [0.0, 3.0])
def test_render_is_the_old_frame_and_draws(noise_levels):
    cfg = SpangleConfig(image_width_px=40, image_height_px=30, camera_gain_noise=0.05,
                        camera_noise_levels=noise_levels)
    ep = Episode(7, cfg)
    try:
        for k in range(3):
            ep.robot.command_base(0.3, 0.4 * (k - 1))
            ep.advance()
            for side in ("left", "right"):
                before = ep.noise_rng.bit_generator.state
                new = ep.camera.render(side, ep.camera.optical_poses()[side])
                after = ep.noise_rng.bit_generator.state
                ep.noise_rng.bit_generator.state = before
                old = _render_as_before(ep.camera, side)
                assert new.dtype == np.uint8 and new.flags.c_contiguous
                assert new.tobytes() == old.tobytes(), (k, side)
                assert ep.noise_rng.bit_generator.state == after   # the same draws
    finally:
        ep.close()


def test_floor_start_x_from_floats_is_the_numpy_scalars(episode):
    ep = episode
    seen = set()
    for k in range(12):   # turning on the spot: the cameras' view of the floor moves
        ep.robot.command_base(0.0, 1.5)
        ep.advance()
        x = ep.camera.floor_start_x()
        assert type(x) is float
        assert x == _floor_start_x_as_before(ep.camera)   # (never NaN)
        assert ep.camera.floor_start_x(ep.camera.optical_poses()) == x
        seen.add(x)
    assert len(seen) > 1


def _command_arm_as_before(robot, rates, gripper_m_s: float) -> None:
    """Robot.command_arm as it was: one setJointMotorControl2 a motor."""
    p = robot.p
    for (joint, force), rate in zip(robot._arm_motors, rates):
        p.setJointMotorControl2(robot.body, joint, p.VELOCITY_CONTROL,
                                targetVelocity=float(rate), force=force)
    for joint, force in robot._finger_motors:
        p.setJointMotorControl2(robot.body, joint, p.VELOCITY_CONTROL,
                                targetVelocity=float(gripper_m_s) / 2, force=force)


def test_arm_in_one_command_is_six_commands():
    cfg = SpangleConfig(cameras=False)
    eps = [Episode(3, cfg), Episode(3, cfg)]
    rng = np.random.default_rng(4)
    try:
        for _ in range(15):
            rates, grip = rng.uniform(-0.6, 0.6, 4), float(rng.uniform(-0.05, 0.05))
            eps[0].robot.command_arm(rates, grip)
            _command_arm_as_before(eps[1].robot, rates, grip)
            for ep in eps:
                ep.advance()
            states = [ep.p.getJointStates(ep.robot.body, ep.robot.joint_ids) for ep in eps]
            assert states[0] == states[1]
        assert eps[0].robot.arm_positions().tolist() != [0.0] * 4
        with pytest.raises(ValueError, match="4 arm rates"):
            eps[0].robot.command_arm(np.zeros(3), 0.0)
    finally:
        for ep in eps:
            ep.close()


def _grasp_point_as_before(ep, depth: float) -> np.ndarray:
    pos, orn = ep.world.handle_pose()
    rot = np.array(ep.p.getMatrixFromQuaternion(orn)).reshape(3, 3)
    return np.asarray(pos) + rot[:, 0] * depth


def test_handle_grasp_point_from_floats_is_the_array_expression(episode):
    ep = episode
    # the handle turned part way, so its axis is not the panel's
    ep.p.resetJointState(ep.world.door, ep.world.handle_joint, 0.3)
    for depth in (0.0, 0.02, 0.1, -0.05, 1e-9):
        new = ep.world.handle_grasp_point(depth)
        assert new.dtype == np.float64 and new.shape == (3,)
        assert new.tobytes() == _grasp_point_as_before(ep, depth).tobytes(), depth

"""The cameras' floor culling hides no floor a camera could see.

Independent check through the depth buffer: wherever a pixel's ray meets the floor inside the
room, something must be drawn at or in front of that floor point. Had the culling started the
floor too far ahead, those pixels would show what lies behind (the background, far walls).
"""

from __future__ import annotations

import numpy as np

from sas_pipe.record.config import RecordConfig
from sas_pipe.robot.spangle.episode import Episode
from sas_pipe.robot.spangle.sensors import CAMERA_FAR_M, CAMERA_NEAR_M
from sas_pipe.robot.spangle.world import OUTSIDE_WALL_M, ROOM_HALF_WIDTH_M


def _see_through_floor(ep, side: str) -> tuple[int, int]:
    """(pixels whose ray meets the floor, of those: drawn behind the floor point)."""
    cam = ep.camera
    pos, rot = cam.optical_pose(side)
    view = ep.p.computeViewMatrix(pos.tolist(), (pos + rot[:, 2]).tolist(),
                                  (-rot[:, 1]).tolist())
    w, h = cam.pinhole.width_px, cam.pinhole.height_px
    _, _, _, depth, _ = ep.p.getCameraImage(w, h, view, cam.proj, shadow=0,
                                            renderer=ep.p.ER_TINY_RENDERER)
    depth = np.asarray(depth, dtype=float).reshape(h, w)
    z_drawn = CAMERA_FAR_M * CAMERA_NEAR_M / (CAMERA_FAR_M - (CAMERA_FAR_M - CAMERA_NEAR_M) * depth)
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(cam.pinhole.K).T   # z = 1
    world = rays @ rot.T
    down = world[..., 2] < -1e-9
    s = np.where(down, -pos[2] / np.where(down, world[..., 2], -1.0), np.inf)  # = camera z
    hit = pos + world * s[..., None]
    inside = down & (hit[..., 0] < ep.world.layout.wall_x_m + OUTSIDE_WALL_M - 0.1) & \
        (np.abs(hit[..., 1]) < ROOM_HALF_WIDTH_M - 0.1) & (s < CAMERA_FAR_M * 0.9)
    behind = inside & (z_drawn > s * 1.02 + 0.01)
    return int(inside.sum()), int(behind.sum())


def test_floor_culling_hides_no_visible_floor():
    ep = Episode(7, RecordConfig())
    try:
        checked = floor_px = 0
        for step in range(400):
            cmd = ep.demo.step(step)
            ep.robot.command_base(cmd.speed_m_s, cmd.turn_rad_s)
            ep.robot.command_arm(cmd.arm_rad_s, cmd.gripper_m_s)
            if step % 40 == 0:
                x0 = ep.camera.floor_start_x()
                assert x0 > ep.robot.base_pose()[0][0] - 0.2      # it does cut the floor
                ep.world.show_floor_from(x0)
                for side in ("left", "right"):
                    inside, behind = _see_through_floor(ep, side)
                    assert behind <= 3, (step, side, behind)     # edge pixels at most
                    floor_px += inside
                    checked += 1
                # and the check is sharp: starting the floor 0.3 m later shows the gap
                ep.world.show_floor_from(x0 + 0.35)
                assert _see_through_floor(ep, "left")[1] > 20
            ep.physics(ep.cfg.substeps)
        assert checked == 20 and floor_px > 1000
    finally:
        ep.close()

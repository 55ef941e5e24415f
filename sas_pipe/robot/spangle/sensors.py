"""Spangle's sensors: the sonar ring, the gripper's touch and beam sensors, the arm's contact
sensors and the stereo cameras. Each reads the simulator the way the real sensor would (rays,
contact points, a rendered pinhole image) and adds the seed's noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from sas_pipe.robot.spangle.constants import (
    CONTACT_SENSORS,
    RAY_MASK,
    SONAR_COUNT,
    SONAR_MAX_RANGE_M,
)
from sas_pipe.robot.spangle.robot import SENSOR_LINKS, Robot

SONAR_HEIGHT_M = 0.05        # above base_link: the ring sits on the base's top edge
SONAR_RANGE_MIN_M = 0.02
TOUCH_THRESHOLD_N = 0.05     # a finger pad reports touch above this normal force
CAMERA_NEAR_M, CAMERA_FAR_M = 0.05, 8.0

# optical frame (z forward, x right, y down) in a camera link (x forward, y left, z up)
OPTICAL_IN_LINK = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def sonar_directions(cfg) -> np.ndarray:
    """(24, n_rays, 2) unit vectors in base_link's xy plane: sonar i points at 2*pi*i/24
    counter-clockwise from forward, its rays fan across the cone."""
    n = cfg.sonar_rays_per_cone
    half = math.radians(cfg.sonar_cone_deg) / 2
    offsets = np.linspace(-half, half, n) if n > 1 else np.zeros(1)
    ang = (2 * np.pi * np.arange(SONAR_COUNT) / SONAR_COUNT)[:, None] + offsets[None, :]
    return np.stack([np.cos(ang), np.sin(ang)], axis=-1)


class SonarRing:
    """24 sonars around base_link; a reading is the nearest hit among the cone's rays."""

    def __init__(self, client, robot: Robot, cfg, rng: np.random.Generator):
        self.p, self.robot, self.cfg, self.rng = client, robot, cfg, rng
        self.dirs = sonar_directions(cfg)
        d = self.dirs.reshape(-1, 2)
        self._dx, self._dy = d[:, :1], d[:, 1:]
        # the rays' ends are computed into these every reading (no arrays made each step)
        self._ends, self._part = np.empty((len(d), 3)), np.empty((len(d), 3))

    def read(self) -> np.ndarray:
        """(24,) ranges in m from base_link's origin; +inf where nothing echoes within range."""
        pos, orn = self.robot.link_frame("base_link")
        # the rotation's rows (getMatrixFromQuaternion is row-major); its columns are the axes
        r = self.p.getMatrixFromQuaternion(orn)
        # origin = pos + z_axis * SONAR_HEIGHT_M and ends = origin + (dx * x_axis + dy * y_axis)
        # * SONAR_MAX_RANGE_M: each value's operations in the same order as on the arrays
        # (Python floats for the 3-vector, the 120 ends in place)
        origin = [pos[0] + r[2] * SONAR_HEIGHT_M, pos[1] + r[5] * SONAR_HEIGHT_M,
                  pos[2] + r[8] * SONAR_HEIGHT_M]
        ends, part = self._ends, self._part
        np.multiply(self._dx, (r[0], r[3], r[6]), out=ends)
        np.multiply(self._dy, (r[1], r[4], r[7]), out=part)
        np.add(ends, part, out=ends)
        np.multiply(ends, SONAR_MAX_RANGE_M, out=ends)
        np.add(origin, ends, out=ends)
        hits = self.p.rayTestBatch([origin] * len(ends), ends.tolist(),
                                   collisionFilterMask=RAY_MASK)
        return sonar_ranges(hits, self.cfg, self.rng.normal(0.0, 1.0, SONAR_COUNT))

    def skip(self) -> None:
        """Draw what a `read` draws from the noise generator, casting no rays: a reader that
        needs no scan keeps the noise of every later reading (joints, images) the same."""
        self.rng.normal(0.0, 1.0, SONAR_COUNT)


def sonar_ranges(hits, cfg, z: np.ndarray) -> np.ndarray:
    """(24,) readings from rayTestBatch's `hits` of the 24 cones' rays in order (a ray's range
    its hit fraction x SONAR_MAX_RANGE_M, +inf if it hits nothing; a sonar's the least of its
    cone's), with `z` (24 standard normal draws) as the noise: sigma = sonar_noise_m +
    sonar_noise_frac x range, at least SONAR_RANGE_MIN_M, +inf beyond SONAR_MAX_RANGE_M.
    Value by value on Python floats: the numpy array expressions of the same operations give the
    same bits (IEEE arithmetic either way; tests/robot/test_ray_groups.py), at a fraction of
    their cost on 24 values every control step."""
    n, inf, top = cfg.sonar_rays_per_cone, math.inf, SONAR_MAX_RANGE_M
    fractions = [h[2] if h[0] >= 0 else inf for h in hits]
    # each cone's least, its rays compared in order (min over the cone's slice); its range
    # the least fraction x SONAR_MAX_RANGE_M: rounding a product by a positive constant keeps
    # the order, so that is the least of the rays' ranges, to the bit (24 products, not 120)
    cones = list(map(min, *(fractions[j::n] for j in range(n)))) if n > 1 else fractions
    noise_m, noise_frac, least = cfg.sonar_noise_m, cfg.sonar_noise_frac, SONAR_RANGE_MIN_M
    # (the settings read once per scan, not per reading)
    out = []
    for fraction, zi in zip(cones, z.tolist()):
        if fraction == inf:
            out.append(inf)
            continue
        true = fraction * top
        noisy = true + zi * (noise_m + noise_frac * true)
        noisy = max(noisy, least)
        out.append(inf if noisy > top else noisy)
    return np.array(out)


@dataclass
class ContactReading:
    gripper_touch: bool
    gripper_beam: bool
    in_contact: list[bool]      # one per CONTACT_SENSORS
    normal_force_n: list[float]


class ContactSensors:
    """Touch on the finger pads, a light beam across the fingers, collision sensors on the arm."""

    def __init__(self, client, robot: Robot):
        self.p, self.robot = client, robot
        self.links = [robot.link[SENSOR_LINKS[name]] for name in CONTACT_SENSORS]

    def _force(self, link: int) -> float:
        # contacts with anything but Spangle itself (PyBullet reports each pair once per body)
        return float(sum(c[9] for c in self.p.getContactPoints(bodyA=self.robot.body,
                                                                  linkIndexA=link)
                         if c[2] != self.robot.body))

    def beam(self) -> bool:
        """True if something lies between the fingers, across their mid-length.

        The emitter and receiver sit 3 mm inside the pads, so an object clamped between the
        pads is crossed by the ray from outside it (a ray starting inside a shape misses it)."""
        (pl, rl), (pr, rr) = (self.robot.link_matrix("finger_left_link"),
                              self.robot.link_matrix("finger_right_link"))
        a = pl + rl[:, 0] * 0.03 + rl[:, 2] * 0.003     # left pad inner face is its z = 0
        b = pr + rr[:, 0] * 0.03 - rr[:, 2] * 0.003
        if np.linalg.norm(b - a) < 0.008:                 # fingers shut: nothing can be between
            return False
        hit = self.p.rayTestBatch([a.tolist()], [b.tolist()], collisionFilterMask=RAY_MASK)[0]
        return hit[0] >= 0

    def read(self) -> ContactReading:
        forces = [self._force(link) for link in self.links]
        in_contact = [f > TOUCH_THRESHOLD_N for f in forces]
        fingers = [CONTACT_SENSORS.index("finger_left"), CONTACT_SENSORS.index("finger_right")]
        return ContactReading(gripper_touch=any(in_contact[i] for i in fingers),
                              gripper_beam=self.beam(), in_contact=in_contact,
                              normal_force_n=forces)


@dataclass(frozen=True)
class Pinhole:
    """The pinhole every camera renders with (OpenCV convention: pixel centres at integers)."""

    width_px: int
    height_px: int
    vfov_deg: float

    @property
    def f_px(self) -> float:
        return (self.height_px / 2) / math.tan(math.radians(self.vfov_deg) / 2)

    @property
    def K(self) -> np.ndarray:
        # OpenGL's viewport maps NDC -1..1 to pixel edges 0..W: the centre is at W/2 - 0.5
        return np.array([[self.f_px, 0.0, self.width_px / 2 - 0.5],
                         [0.0, self.f_px, self.height_px / 2 - 0.5], [0.0, 0.0, 1.0]])

    def projection_matrix(self, client) -> list[float]:
        return client.computeProjectionMatrixFOV(self.vfov_deg, self.width_px / self.height_px,
                                                 CAMERA_NEAR_M, CAMERA_FAR_M)


LEVELS = np.arange(256, dtype=np.uint8)   # every value of an 8-bit channel
LEVELS.flags.writeable = False


def exposure_table(gain: float) -> np.ndarray:
    """(256,) uint8: each 8-bit level v at exposure `gain`, v * gain (float64) clipped to
    [0, 255] and truncated, as `(rgb * gain).clip(0, 255).astype(np.uint8)` gives every
    pixel of an image to the bit (the value depends on v alone): an image is exposed by
    looking its values up (`cv2.LUT`), not through a float frame of 8 bytes a channel."""
    table = LEVELS * gain
    # np.clip's maximum then minimum, without np.clip's own overhead (the same values)
    np.maximum(table, 0, out=table)
    np.minimum(table, 255, out=table)
    return table.astype(np.uint8)


class StereoCamera:
    """The two head cameras; renders RGB with PyBullet's TinyRenderer (CPU, deterministic)."""

    def __init__(self, client, robot: Robot, cfg, rng: np.random.Generator):
        self.p, self.robot, self.cfg, self.rng = client, robot, cfg, rng
        self.pinhole = Pinhole(cfg.image_width_px, cfg.image_height_px, cfg.camera_vfov_deg)
        self.proj = self.pinhole.projection_matrix(client)
        # the image corners' rays in the optical frame (floor_start_x, every camera step)
        ph = self.pinhole
        self._corner_rays = np.array([[-0.5, -0.5, 1.0], [ph.width_px - 0.5, -0.5, 1.0],
                                      [-0.5, ph.height_px - 0.5, 1.0],
                                      [ph.width_px - 0.5, ph.height_px - 0.5, 1.0]]
                                     ) @ np.linalg.inv(ph.K).T

    def optical_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """side -> `optical_pose(side)` of both cameras (a camera step's floor view and its
        renders take the same poses: read once)."""
        return {side: self.optical_pose(side) for side in ("left", "right")}

    def floor_start_x(self, poses: dict[str, tuple[np.ndarray, np.ndarray]] | None = None
                      ) -> float:
        """Smallest world x of floor either camera can see (the frustum's downward edges
        meet the floor there), less a margin; -inf if a camera faces backwards. poses: the
        cameras' `optical_poses()` in the state (default: read here)."""
        corners = self._corner_rays
        xs = []
        for pos, rot in (poses or self.optical_poses()).values():
            # The visible floor is the polygon where the frustum meets the floor plane; its
            # smallest x is at a corner ray that goes down, or (if a corner ray points back,
            # -x) unbounded: then draw the whole floor. (The rays' floats: the arithmetic of
            # numpy's scalars, without them.)
            rays = (corners @ rot.T).tolist()
            if any(ray[0] <= 0.0 for ray in rays):
                return -math.inf
            x, z = float(pos[0]), float(pos[2])
            xs += [x + ray[0] * (-z / ray[2]) for ray in rays if ray[2] < -1e-9]
        return min(xs) - 0.05 if xs else math.inf

    def optical_pose(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """(position, 3x3 rotation) of the camera's optical frame in the world."""
        pos, rot = self.robot.link_matrix(f"camera_{side}")
        return pos, rot @ OPTICAL_IN_LINK

    def render(self, side: str, pose: tuple[np.ndarray, np.ndarray] | None = None
               ) -> np.ndarray:
        """(H, W, 3) uint8 RGB image, with the seed's pixel noise. pose: the camera's
        `optical_pose(side)` in the state (default: read here)."""
        pos, rot = pose or self.optical_pose(side)
        # exposure jitter, the whole frame at once: drawn (and its table made) before the
        # render, which draws nothing, so the generator's stream is the same
        table = (exposure_table(1.0 + self.rng.normal(0.0, self.cfg.camera_gain_noise))
                 if self.cfg.camera_gain_noise > 0 else None)
        # optical z forward, y down: look along z, up is -y
        view = self.p.computeViewMatrix(pos.tolist(), (pos + rot[:, 2]).tolist(),
                                        (-rot[:, 1]).tolist())
        w, h = self.pinhole.width_px, self.pinhole.height_px
        _, _, rgba, _, _ = self.p.getCameraImage(w, h, view, self.proj, shadow=0,
                                                 lightDirection=[0.4, 0.3, 1.0],
                                                 renderer=self.p.ER_TINY_RENDERER,
                                                 flags=self.p.ER_NO_SEGMENTATION_MASK)
        rgb = cv2.cvtColor(np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4),
                           cv2.COLOR_RGBA2RGB)
        if table is not None:
            cv2.LUT(rgb, table, dst=rgb)
        # (in place on the float frame: the same values with fewer copies of the image)
        if self.cfg.camera_noise_levels > 0:
            noise = self.rng.normal(0.0, self.cfg.camera_noise_levels, rgb.shape)
            noise += rgb
            rgb = np.clip(noise, 0, 255, out=noise).astype(np.uint8)
        return rgb

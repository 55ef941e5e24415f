"""One episode of the Panda's task: the world of a seed (the puck, the target marker, a
distractor puck), the arm, its sensors (joint encoders, a fixed overhead camera), and the
physics.

`Episode` owns a fresh PyBullet DIRECT client, so a seed gives the same simulation whatever ran
before it. Randomness: a seed's SeedSequence spawns the world's, the sensors' and the command
noise's generators (the world and the sensor noise are the same whether or not the commands are
perturbed).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import sys
from collections.abc import Collection, Iterator, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from sas_pipe.robot.bullet_state import restore_bullet, save_bullet
from sas_pipe.robot.panda import constants as K
from sas_pipe.robot.panda.config import PandaConfig
from sas_pipe.robot.panda.demonstrator import Command, Demonstrator


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """File descriptors 1 and 2 to /dev/null for a moment: importing pybullet and connecting
    print a banner at the C level."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in [*saved, devnull]:
            os.close(fd)

SOLVER_ITERATIONS = 30
CAMERA_EYE_M = (1.2, 0.0, 0.9)       # ahead of the workspace, facing the arm, looking down
CAMERA_TARGET_M = (0.55, 0.0, 0.05)
CAMERA_UP = (0.0, 0.0, 1.0)
CAMERA_VFOV_DEG = 45.0
CAMERA_NEAR_M, CAMERA_FAR_M = 0.1, 3.0


@dataclass(frozen=True)
class Layout:
    """The world of a seed: the puck, the target and the distractor on the floor (x, y, m)."""

    puck_xy: tuple[float, float]
    target_xy: tuple[float, float]
    distractor_xy: tuple[float, float]

    def to_dict(self) -> dict:
        return {k: list(v) for k, v in asdict(self).items()}


def random_layout(rng: np.random.Generator, cfg: PandaConfig) -> Layout:
    """The puck ahead of the base, the target `push_distance_m` away to the left or right (the
    heading jittered), the distractor on the far side of the puck from the target."""
    j = cfg.puck_jitter_m
    puck = np.array([cfg.puck_x_m + rng.uniform(-j, j), rng.uniform(-j, j)])
    side = 1.0 if rng.uniform() < 0.5 else -1.0
    heading = side * math.pi / 2 + rng.uniform(-1, 1) * cfg.push_heading_jitter_rad
    dist = cfg.push_distance_m + rng.uniform(-1, 1) * cfg.push_distance_jitter_m
    u = np.array([math.cos(heading), math.sin(heading)])
    target = puck + dist * u
    # ahead of the push line's far end, off to one side: in view, never in the way
    normal = np.array([-u[1], u[0]]) * (1.0 if rng.uniform() < 0.5 else -1.0)
    distractor = puck + rng.uniform(0.12, 0.2) * normal + rng.uniform(-0.05, 0.05) * u
    return Layout(tuple(map(float, puck)), tuple(map(float, target)),
                  tuple(map(float, distractor)))


@dataclass
class StepData:
    """Everything observed and commanded at one control step."""

    step: int
    t: float
    joint_position: np.ndarray   # (len(ALL_JOINTS),) with encoder noise
    joint_velocity: np.ndarray
    joint_effort: np.ndarray
    command: Command
    image: np.ndarray | None     # HxWx3 RGB on camera steps

    def with_command(self, command: Command) -> StepData:
        return StepData(self.step, self.t, self.joint_position, self.joint_velocity,
                        self.joint_effort, command, None)


class Camera:
    """The fixed overhead camera (TinyRenderer, CAMERA_WIDTH_PX x CAMERA_HEIGHT_PX)."""

    def __init__(self, p):
        self.p = p
        self.width, self.height = K.CAMERA_WIDTH_PX, K.CAMERA_HEIGHT_PX
        self.view = p.computeViewMatrix(CAMERA_EYE_M, CAMERA_TARGET_M, CAMERA_UP)
        self.proj = p.computeProjectionMatrixFOV(CAMERA_VFOV_DEG, self.width / self.height,
                                                 CAMERA_NEAR_M, CAMERA_FAR_M)
        f = self.height / (2 * math.tan(math.radians(CAMERA_VFOV_DEG) / 2))
        self.K = np.array([[f, 0, self.width / 2], [0, f, self.height / 2], [0, 0, 1]])

    def render(self) -> np.ndarray:
        import pybullet

        _, _, rgba, _, _ = self.p.getCameraImage(self.width, self.height, self.view, self.proj,
                                                 renderer=pybullet.ER_TINY_RENDERER,
                                                 shadow=0, flags=pybullet.ER_NO_SEGMENTATION_MASK)
        return np.asarray(rgba, np.uint8).reshape(self.height, self.width, 4)[:, :, :3].copy()

    def optical_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Position and xyzw rotation of the optical frame (z along the view, x right, y down)."""
        from scipy.spatial.transform import Rotation

        z = np.subtract(CAMERA_TARGET_M, CAMERA_EYE_M)
        z = z / np.linalg.norm(z)
        up = np.asarray(CAMERA_UP, float)
        y = -(up - (up @ z) * z)
        y = y / np.linalg.norm(y)
        x = np.cross(y, z)
        return np.asarray(CAMERA_EYE_M, float), Rotation.from_matrix(
            np.column_stack([x, y, z])).as_quat()


class Episode:
    """The simulation of one seeded episode (the interface's Episode)."""

    def __init__(self, seed: int, cfg: PandaConfig, layout: Layout | None = None):
        self.seed, self.cfg = seed, cfg
        world_rng, noise_rng, command_rng = (np.random.default_rng(s)
                                             for s in np.random.SeedSequence(seed).spawn(3))
        self.layout = layout or random_layout(world_rng, cfg)
        self.noise_rng, self.command_rng = noise_rng, command_rng
        with _quiet():
            import pybullet
            import pybullet_data
            from pybullet_utils.bullet_client import BulletClient

            self.p = BulletClient(connection_mode=pybullet.DIRECT)
            self.data_dir = pybullet_data.getDataPath()
        p = self.p
        p.setPhysicsEngineParameter(fixedTimeStep=1.0 / cfg.physics_rate_hz,
                                    numSolverIterations=SOLVER_ITERATIONS,
                                    deterministicOverlappingPairs=1)
        p.setGravity(0, 0, -9.81)
        self._build_world(pybullet)
        self.camera = Camera(p)
        self.demo = Demonstrator(self)
        self._idle: dict[int, Command] = {}
        self.step_count = 0
        self.hold()
        for _ in range(int(0.3 * cfg.physics_rate_hz)):   # settle, not logged
            p.stepSimulation()

    # --- the world ------------------------------------------------------------------------
    def _build_world(self, pybullet) -> None:
        p, lay = self.p, self.layout
        floor = p.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[1.5, 1.5, 0.01])
        floor_vis = p.createVisualShape(pybullet.GEOM_BOX, halfExtents=[1.5, 1.5, 0.01],
                                        rgbaColor=[0.55, 0.55, 0.55, 1])
        self.floor = p.createMultiBody(0, floor, floor_vis, [0, 0, -0.01])
        self.robot = p.loadURDF(os.path.join(self.data_dir, K.URDF), [0, 0, 0],
                                useFixedBase=True)
        self.joint_index = {p.getJointInfo(self.robot, j)[1].decode(): j
                            for j in range(p.getNumJoints(self.robot))}
        self.all_idx = [self.joint_index[n] for n in K.ALL_JOINTS]
        self.driven_idx = [self.joint_index[n] for n in K.DRIVEN_JOINTS]
        for link in (8, 9, 10):   # the hand and the fingers: the hand blob
            p.changeVisualShape(self.robot, link, rgbaColor=[*K.HAND_RGB, 1], textureUniqueId=-1)
        for name, q in zip(K.ARM_JOINTS, K.HOME_RAD):
            p.resetJointState(self.robot, self.joint_index[name], q)
        for name in K.FINGER_JOINTS:
            p.resetJointState(self.robot, self.joint_index[name], 0.0)
        self.puck = self._cylinder(pybullet, lay.puck_xy, K.PUCK_RGB)
        self.distractor = self._cylinder(pybullet, lay.distractor_xy, K.DISTRACTOR_RGB)
        vis = p.createVisualShape(pybullet.GEOM_CYLINDER, radius=K.TARGET_RADIUS_M,
                                  length=0.002, rgbaColor=[*K.TARGET_RGB, 1])
        self.target = p.createMultiBody(0, -1, vis, [*lay.target_xy, 0.001])
        for body in (self.floor, self.puck, self.distractor):
            p.changeDynamics(body, -1, lateralFriction=0.6, spinningFriction=0.001,
                             rollingFriction=0.0)

    def _cylinder(self, pybullet, xy, rgb) -> int:
        """A puck (the distractor is one too) standing on the floor at `xy`."""
        p = self.p
        col = p.createCollisionShape(pybullet.GEOM_CYLINDER, radius=K.PUCK_RADIUS_M,
                                     height=K.PUCK_HEIGHT_M)
        vis = p.createVisualShape(pybullet.GEOM_CYLINDER, radius=K.PUCK_RADIUS_M,
                                  length=K.PUCK_HEIGHT_M, rgbaColor=[*rgb, 1])
        return p.createMultiBody(K.PUCK_MASS_KG, col, vis, [*xy, K.PUCK_HEIGHT_M / 2])

    def hold(self) -> None:
        """The joints not driven hold the home pose, the fingers shut (position motors; not
        part of Bullet's saved state, so applied again after a restore)."""
        import pybullet

        p = self.p
        for name, q in zip(K.ARM_JOINTS, K.HOME_RAD):
            j = self.joint_index[name]
            if j not in self.driven_idx:
                p.setJointMotorControl2(self.robot, j, pybullet.POSITION_CONTROL, targetPosition=q,
                                        force=K.JOINT_FORCE_N)
        for name in K.FINGER_JOINTS:
            p.setJointMotorControl2(self.robot, self.joint_index[name], pybullet.POSITION_CONTROL,
                                    targetPosition=0.0, force=20.0)
        self.command_joints(np.zeros(len(K.DRIVEN_JOINTS)))

    def command_joints(self, qd: np.ndarray) -> np.ndarray:
        """Velocity commands of the driven joints (clipped to their limit); returns them."""
        import pybullet

        lim = K.DRIVEN_VELOCITY_LIMIT_RAD_S
        qd = np.clip(np.asarray(qd, float), -lim, lim)
        self.p.setJointMotorControlArray(self.robot, self.driven_idx, pybullet.VELOCITY_CONTROL,
                                         targetVelocities=qd.tolist(),
                                         forces=[K.JOINT_FORCE_N] * len(self.driven_idx))
        return qd

    # --- the state ------------------------------------------------------------------------
    def hand(self) -> np.ndarray:
        """World position of the fingertip point (panda_grasptarget)."""
        return np.array(self.p.getLinkState(self.robot, K.HAND_LINK,
                                            computeForwardKinematics=True)[4])

    def hand_pose(self):
        s = self.p.getLinkState(self.robot, K.HAND_LINK, computeForwardKinematics=True)
        return np.array(s[4]), np.array(s[5])

    def puck_pose(self):
        pos, quat = self.p.getBasePositionAndOrientation(self.puck)
        return np.array(pos), np.array(quat)

    def puck_xy(self) -> np.ndarray:
        return self.puck_pose()[0][:2]

    def target_xy(self) -> np.ndarray:
        return np.array(self.layout.target_xy)

    def joint_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        states = self.p.getJointStates(self.robot, self.all_idx)
        return (np.array([s[0] for s in states]), np.array([s[1] for s in states]),
                np.array([s[3] for s in states]))

    def hand_jacobian(self) -> np.ndarray:
        """d(fingertip point)/d(driven joints), 3x3."""
        movable = [j for j in range(self.p.getNumJoints(self.robot))
                   if self.p.getJointInfo(self.robot, j)[2] != 4]
        q = [s[0] for s in self.p.getJointStates(self.robot, movable)]
        lin, _ = self.p.calculateJacobian(self.robot, K.HAND_LINK, [0, 0, 0], q,
                                          [0.0] * len(q), [0.0] * len(q))
        lin = np.asarray(lin)
        return lin[:, [movable.index(j) for j in self.driven_idx]]

    # --- stepping -------------------------------------------------------------------------
    def observe(self, step: int, camera: bool = True):
        q, dq, eff = self.joint_states()
        q = q + self.noise_rng.normal(0.0, self.cfg.joint_noise_rad, q.shape)
        image = self.camera.render() if camera and step % self.cfg.camera_every == 0 else None
        return q, dq, eff, image

    def physics(self, n: int) -> None:
        for _ in range(n):
            self.p.stepSimulation()

    def run(self, sink=None) -> bool:
        """Run the demonstrator to the end (success, failure or max_duration_s)."""
        max_steps = math.ceil(self.cfg.max_duration_s * self.cfg.control_rate_hz)
        skill = -1
        while not self.demo.done and self.step_count < max_steps:
            step = self.step_count
            if self.demo.skill != skill:
                skill = self.demo.skill
                if sink is not None:
                    sink.skill_start(self, skill, step)
            q, dq, eff, image = self.observe(step)
            cmd = self.demo.step(step)
            self.perturb(cmd)
            cmd.qd = self.command_joints(cmd.qd)
            if sink is not None:
                sink.control_step(self, StepData(step, step / self.cfg.control_rate_hz, q, dq,
                                                 eff, cmd, image))
            self.physics(self.cfg.substeps)
            self.step_count += 1
        if not self.demo.done:
            self.demo.failure = f"did not finish within max_duration_s={self.cfg.max_duration_s}"
        return self.demo.success

    def perturb(self, cmd: Command) -> None:
        """DART: white noise on the driven joints' commands (PandaConfig.command_noise_frac);
        the demonstrator's next command answers the state it causes."""
        frac = self.cfg.command_noise_frac
        if frac > 0.0:
            cmd.qd = cmd.qd + self.command_rng.normal(0.0, frac, cmd.qd.shape) * (
                K.DRIVEN_VELOCITY_LIMIT_RAD_S)

    # --- saving and restoring -------------------------------------------------------------
    def save_bullet(self) -> bytes:
        return save_bullet(self.p)

    def snapshot(self, step: int) -> dict:
        return {"step": step, "seed": self.seed, "demonstrator": self.demo.state_dict(),
                "noise_rng": self.noise_rng.bit_generator.state,
                "command_rng": self.command_rng.bit_generator.state}

    def restore(self, bullet: bytes, snapshot: dict, *, controller: bool = True) -> None:
        if snapshot["seed"] != self.seed:
            raise ValueError(f"snapshot of seed {snapshot['seed']} restored into seed {self.seed}")
        restore_bullet(self.p, bullet)
        self.hold()
        if controller:
            self.demo.load_state_dict(snapshot["demonstrator"])
        else:
            self.demo.skill = int(snapshot["demonstrator"]["skill"])
        self.noise_rng.bit_generator.state = snapshot["noise_rng"]
        self.command_rng.bit_generator.state = snapshot["command_rng"]
        self.step_count = int(snapshot["step"])

    @property
    def last_step(self) -> int:
        return self.step_count - 1

    # --- the closed loop's Episode --------------------------------------------------------
    @property
    def skill(self) -> int:
        return self.demo.skill

    @skill.setter
    def skill(self, index: int) -> None:
        self.demo.skill = int(index)

    def observation(self, step: int, cameras: Sequence[str],
                    topics: Collection[str] | None = None) -> StepData:
        """The recorder's observation at `step`, the camera rendered only if asked for, with a
        placeholder command (nothing chosen yet)."""
        q, dq, eff, image = self.observe(step, camera=bool(cameras))
        idle = self._idle.get(self.demo.skill)
        if idle is None:
            idle = self._idle[self.demo.skill] = Command(self.demo.skill, "",
                                                         np.zeros(len(K.DRIVEN_JOINTS)))
        return StepData(step, step / self.cfg.control_rate_hz, q, dq, eff, idle, image)

    def send(self, cmd: Command) -> None:
        self.command_joints(cmd.qd)

    def advance(self) -> None:
        self.physics(self.cfg.substeps)

    def points(self) -> list[np.ndarray]:
        """The base and the fingertip point (Panda.tracked_frames)."""
        return [np.array(self.p.getBasePositionAndOrientation(self.robot)[0]), self.hand()]

    def close(self) -> None:
        self.p.disconnect()

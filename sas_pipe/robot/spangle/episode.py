"""One demonstration: build the world for a seed, run the demonstrator, read the sensors.

`Episode` owns a fresh PyBullet DIRECT client (nothing is shared between demonstrations, so a
seed gives the same simulation whatever ran before it). `run(sink)` calls `sink.control_step`
once per control step with everything the log needs; the sink decides what to write.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import math
import os
import sys
from collections.abc import Collection, Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sas_pipe.robot.bullet_state import restore_bullet
from sas_pipe.robot.spangle.config import SpangleConfig
from sas_pipe.robot.spangle.constants import (
    ARM_VELOCITY_LIMIT_RAD_S,
    BASE_SPEED_LIMIT_M_S,
    BASE_TURN_LIMIT_RAD_S,
    GRIPPER_OPENING_LIMITS_M,
    ROBOT_MASK,
    SEGMENTS,
    TOPIC_CONTACTS,
    TOPIC_JOINT_STATES,
    TOPIC_SONAR,
)
from sas_pipe.robot.spangle.demonstrator import DRIVES, STOW_RAD, Command, Demonstrator
from sas_pipe.robot.spangle.robot import ARM_DOF, Robot, gripper_rate
from sas_pipe.robot.spangle.sensors import ContactReading, ContactSensors, SonarRing, StereoCamera
from sas_pipe.robot.spangle.world import World, WorldLayout, random_layout

# Contact solver iterations per physics step: 20 holds the grasp and the wheel contacts as well
# as Bullet's default 50 did in the 20-seed check, at half the cost.
SOLVER_ITERATIONS = 20
CAMERA_SIDES = ("left", "right")
ARM_VELOCITY_LIMITS = np.array([ARM_VELOCITY_LIMIT_RAD_S[n] for n in ARM_DOF])


@dataclass
class StepData:
    """Everything observed and commanded at one control step (time t = step / rate)."""

    step: int
    t: float
    joint_position: np.ndarray   # (len(ALL_JOINTS),) with encoder noise
    joint_velocity: np.ndarray
    joint_effort: np.ndarray
    sonar_m: np.ndarray          # (24,)
    contacts: ContactReading
    command: Command
    images: dict[str, np.ndarray] | None   # {"left": HxWx3 RGB, "right": ...} on camera steps

    def with_command(self, command: Command) -> StepData:
        """This step with `command` and no images (the step's command messages)."""
        return StepData(self.step, self.t, self.joint_position, self.joint_velocity,
                        self.joint_effort, self.sonar_m, self.contacts, command, None)


class Sink(Protocol):
    def control_step(self, episode: Episode, data: StepData) -> None: ...

    def segment_start(self, episode: Episode, segment: int, step: int) -> None: ...


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Send file descriptors 1 and 2 to /dev/null for a moment (C-level output included):
    importing pybullet and connecting print a build banner and 'argv[0]=' on every call."""
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:              # no usable descriptors: nothing to silence
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)   # C stdio buffers go to /dev/null, not later
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved + [devnull]:
            os.close(fd)


@functools.cache
def _client_class() -> type:
    """A pybullet_utils BulletClient that binds each of its functions once (imported on the
    first Episode, under `_quiet_stdout`). BulletClient's own `__getattr__` builds a new
    partial on every call: some 50 calls a control step (12 physics steps, their latch checks,
    the motor commands, the sensors) at about 3 us each, a tenth of a rollout's step."""
    from pybullet_utils.bullet_client import BulletClient

    class Client(BulletClient):
        def __getattr__(self, name: str):
            attribute = super().__getattr__(name)
            if name != "disconnect":   # the same function on the same client, kept
                self.__dict__[name] = attribute
            return attribute

    return Client


def start_pose(rng: np.random.Generator, cfg: SpangleConfig) -> tuple[float, float, float]:
    return (float(rng.uniform(-1, 1) * cfg.start_jitter_m),
            float(rng.uniform(-1, 1) * cfg.start_jitter_m),
            float(rng.uniform(-1, 1) * cfg.start_yaw_jitter_rad))


class Episode:
    """The simulation of one seeded demonstration."""

    def __init__(self, seed: int, cfg: SpangleConfig, layout: WorldLayout | None = None,
                 start: tuple[float, float, float] | None = None, *,
                 rays_skip_robot: bool = False):
        """rays_skip_robot: the robot's collision mask that lets the sensors' rays skip its
        links untested (ROBOT_MASK; constants.py, "collision groups": the same contacts and the
        same ray hits, the sonar at under half its cost), for the closed loop; False, the mask
        the recorder builds the robot with (its logs' saved states carry it)."""
        self.seed, self.cfg = seed, cfg
        seq = np.random.SeedSequence(seed)
        # a third child for the command noise: the first two (and so the world and the sensor
        # noise of a seed) are the same whether or not the commands are perturbed
        world_rng, noise_rng, command_rng = (np.random.default_rng(s) for s in seq.spawn(3))
        self.layout = layout or random_layout(world_rng, cfg)
        self.start = start or start_pose(world_rng, cfg)
        with _quiet_stdout():   # imported here: its import prints a banner to fd 1
            import pybullet

            self.p = _client_class()(connection_mode=pybullet.DIRECT)
        self.p.setPhysicsEngineParameter(fixedTimeStep=1.0 / cfg.physics_rate_hz,
                                         numSolverIterations=SOLVER_ITERATIONS,
                                         deterministicOverlappingPairs=1)
        self.p.setGravity(0, 0, -9.81)
        self.world = World(self.p, self.layout)
        self.robot = Robot(self.p, *self.start, arm_start_rad=STOW_RAD,
                           mask=ROBOT_MASK if rays_skip_robot else 0xFFFF)
        self.noise_rng = noise_rng
        self.command_rng = command_rng
        self.sonar = SonarRing(self.p, self.robot, cfg, noise_rng)
        self.contacts = ContactSensors(self.p, self.robot)
        self.camera = StereoCamera(self.p, self.robot, cfg, noise_rng) if cfg.cameras else None
        self.demo = Demonstrator(self.robot, self.world, cfg)
        self._idle_commands: dict[int, Command] = {}
        self.step_count = 0
        self.settle()

    def settle(self, seconds: float = 0.5) -> None:
        """Let the robot come to rest on its wheels before t = 0 (not logged)."""
        for _ in range(int(seconds * self.cfg.physics_rate_hz)):
            self.p.stepSimulation()

    def physics(self, n: int) -> None:
        step, latch = self.p.stepSimulation, self.world.update_latch
        for _ in range(n):
            step()
            latch()

    def observe(self, step: int, cameras: Sequence[str] = CAMERA_SIDES, *, sonar: bool = True,
                contacts: bool = True, joints: bool = True
                ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None,
                           np.ndarray | None, ContactReading | None, dict | None]:
        """The sensors at `step`: joints (with encoder noise), sonar, contacts, and on camera
        steps the images of `cameras` (rendering is most of a step's cost, so evaluate asks
        only for the cameras its programs read; the recorder renders both). sonar=False,
        contacts=False or joints=False: that reading is not taken (None), for a reader that
        uses none of it; the noise of the others is the same either way (the encoders' noise
        is drawn all the same)."""
        if joints:
            q, dq, eff = self.robot.joint_states()
            q = q + self.noise_rng.normal(0.0, self.cfg.joint_noise_rad, q.shape)
        else:
            q = dq = eff = None
            self.noise_rng.normal(0.0, self.cfg.joint_noise_rad, (len(self.robot.joint_ids),))
        if sonar:
            scan = self.sonar.read()
        else:
            scan = None
            self.sonar.skip()
        touch = self.contacts.read() if contacts else None
        images = None
        if self.camera is not None and cameras and step % self.cfg.camera_every == 0:
            poses = self.camera.optical_poses()
            self.world.show_floor_from(self.camera.floor_start_x(poses))
            images = {side: self.camera.render(side, poses[side]) for side in cameras}
        return q, dq, eff, scan, touch, images

    def run(self, sink: Sink | None = None) -> bool:
        """Run to the end (success, failure or max_duration_s); returns success."""
        max_steps = math.ceil(self.cfg.max_duration_s * self.cfg.control_rate_hz)
        segment = -1
        while not self.demo.done and self.step_count < max_steps:
            step = self.step_count
            t = step / self.cfg.control_rate_hz
            if self.demo.segment != segment:
                segment = self.demo.segment
                if sink is not None:
                    sink.segment_start(self, segment, step)
            q, dq, eff, sonar, contacts, images = self.observe(step)
            cmd = self.demo.step(step)
            self.perturb(cmd)
            # log what the wheels were actually asked for, after the base's limits
            cmd.speed_m_s, cmd.turn_rad_s = self.robot.command_base(cmd.speed_m_s, cmd.turn_rad_s)
            self.robot.command_arm(cmd.arm_rad_s, cmd.gripper_m_s)
            if sink is not None:
                sink.control_step(self, StepData(step, t, q, dq, eff, sonar, contacts, cmd,
                                                 images))
            self.physics(self.cfg.substeps)
            self.step_count += 1
        if not self.demo.done:
            self.demo.failure = f"did not finish within max_duration_s={self.cfg.max_duration_s}"
        return self.demo.success

    def perturb(self, cmd: Command) -> None:
        """Add SpangleConfig.command_noise_frac's white noise to the commands of the controller
        the demonstrator runs in this segment (DART: Laskey et al., "DART: Noise Injection for
        Robust Imitation Learning", CoRL 2017). The demonstrator's next command answers the
        disturbance from the state it causes, so the logs show how a command level off the
        demonstrated one is brought back: a policy fitted on increments (DESIGN.md, featurize)
        cannot learn that from noise-free demonstrations, where the level is always on it."""
        frac = self.cfg.command_noise_frac
        if frac <= 0.0:
            return
        drives = DRIVES[SEGMENTS[cmd.segment]]
        if drives == "base":
            dv, dw = self.command_rng.normal(0.0, frac, 2)
            cmd.speed_m_s += float(dv) * BASE_SPEED_LIMIT_M_S
            cmd.turn_rad_s += float(dw) * BASE_TURN_LIMIT_RAD_S
        elif drives == "arm":
            noisy = cmd.arm_rad_s + self.command_rng.normal(0.0, frac, 4) * ARM_VELOCITY_LIMITS
            cmd.arm_rad_s = np.clip(noisy, -ARM_VELOCITY_LIMITS, ARM_VELOCITY_LIMITS)
            if self.cfg.gripper_noise_frac > 0.0:
                self._perturb_gripper(cmd)

    def _perturb_gripper(self, cmd: Command) -> None:
        """SpangleConfig.gripper_noise_frac: the same noise on the gripper's set-point (a
        fraction of the opening range), the servo's rate recomputed from it. Drawn after the
        arm's, and only when asked for, so the default's noise sequence is unchanged."""
        lo, hi = GRIPPER_OPENING_LIMITS_M
        draw = float(self.command_rng.normal(0.0, self.cfg.gripper_noise_frac))
        cmd.gripper_target_m = float(np.clip(cmd.gripper_target_m + draw * (hi - lo), lo, hi))
        cmd.gripper_m_s = gripper_rate(cmd.gripper_target_m, self.robot.gripper_opening())

    def snapshot(self, step: int) -> dict:
        """Everything besides the simulator's own state needed to resume at `step`: the
        demonstrator's controller state, the latch and the noise generator."""
        return {"step": step, "seed": self.seed, "latched": self.world.latched,
                "demonstrator": self.demo.state_dict(),
                "noise_rng": self.noise_rng.bit_generator.state,
                "command_rng": self.command_rng.bit_generator.state}

    def restore(self, bullet: bytes | str | os.PathLike[str], snapshot: dict, *,
                controller: bool = True) -> None:
        """Resume at a stored segment start: `bullet` is a log's `state/<segment>.bullet`
        attachment (its bytes, or a file holding them), `snapshot` its `state/<segment>.json`.
        The episode must have been built with the same seed and config (the same world).

        Restored: the simulator's state, the latch (its motors are not part of Bullet's state),
        the noise generator, the step count and the demonstrator's segment. controller=False
        leaves the demonstrator's controller state (PID, phase, targets) alone: a rollout that
        replaces the demonstrator needs only its segment, and a log's controller state follows
        the version of the demonstrator that recorded it."""
        if snapshot["seed"] != self.seed:
            raise ValueError(f"snapshot of seed {snapshot['seed']} restored into seed {self.seed}")
        restore_bullet(self.p, bullet)
        self.world.latched = bool(snapshot["latched"])
        # World has no public way to set the latch: a use inside record, where World lives
        self.world._apply_latch_motors()
        if controller:
            self.demo.load_state_dict(snapshot["demonstrator"])
        else:
            self.demo.segment = int(snapshot["demonstrator"]["segment"])
        self.noise_rng.bit_generator.state = snapshot["noise_rng"]
        if "command_rng" in snapshot:   # logs recorded before the command noise lack it
            self.command_rng.bit_generator.state = snapshot["command_rng"]
        self.step_count = int(snapshot["step"])

    @property
    def last_step(self) -> int:
        return self.step_count - 1

    # --- the closed loop's Episode (sas_pipe/robot/interface.py) -----------------------------
    @property
    def skill(self) -> int:
        """The index of the segment in force (the demonstrator's, or a restored one's; set by
        a controller that runs several skills in turn: the segment clock the messages carry)."""
        return self.demo.segment

    @skill.setter
    def skill(self, index: int) -> None:
        self.demo.segment = int(index)

    def observation(self, step: int, cameras: Sequence[str],
                    topics: Collection[str] | None = None) -> StepData:
        """The recorder's observation at `step` (`observe`), rendering only `cameras` and, given
        `topics` (the topics whose messages will be built), taking the sonar, contact and joint
        readings only where their topics are among them (None: all), with a placeholder
        command (nothing chosen yet; command topics are never fed to sensor programs). A side
        not rendered repeats a rendered one (the sink writes both; that message is never
        built, fed or logged)."""
        q, dq, eff, sonar, contacts, images = self.observe(
            step, cameras, sonar=topics is None or TOPIC_SONAR in topics,
            contacts=topics is None or TOPIC_CONTACTS in topics,
            joints=topics is None or TOPIC_JOINT_STATES in topics)
        if images is not None:
            for side in CAMERA_SIDES:
                images.setdefault(side, images[cameras[0]])
        idle = self._idle_commands.get(self.demo.segment)
        if idle is None:   # one per segment: only read (the segment message)
            idle = self._idle_commands[self.demo.segment] = Command(
                self.demo.segment, 0.0, 0.0, np.zeros(4), 0.0, np.zeros(4), 0.0)
        return StepData(step, step / self.cfg.control_rate_hz, q, dq, eff, sonar, contacts,
                        idle, images)

    def send(self, cmd) -> None:
        """Send an actuator's RobotCommand (base speed and turn, arm and gripper rates). A motor
        keeps its last command: one the same to the bit as the last sent through `send` (the
        base, for an arm program) is not sent again, so code that commands the robot directly
        must not mix with `send` in one episode (a rollout uses only `send`)."""
        base = (float(cmd.speed_m_s).hex(), float(cmd.turn_rad_s).hex())
        if base != getattr(self, "_sent_base", None):
            self.robot.command_base(cmd.speed_m_s, cmd.turn_rad_s)
            self._sent_base = base
        arm = (cmd.arm_rad_s.tobytes(), float(cmd.gripper_m_s).hex())
        if arm != getattr(self, "_sent_arm", None):
            self.robot.command_arm(cmd.arm_rad_s, cmd.gripper_m_s)
            self._sent_arm = arm

    def advance(self) -> None:
        """Physics to the next control step."""
        self.physics(self.cfg.substeps)

    def points(self) -> list[np.ndarray]:
        """World positions of base_link and the wrist marker (Spangle.tracked_frames)."""
        robot = self.robot   # base_pose's position (its yaw is not needed here)
        return [np.asarray(self.p.getBasePositionAndOrientation(robot.body)[0]),
                robot.link_frame("wrist_marker_link")[0]]

    def close(self) -> None:
        self.p.disconnect()

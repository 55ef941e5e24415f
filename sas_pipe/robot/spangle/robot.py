"""Spangle in PyBullet: loading data/spangle.urdf, and its actuators.

Base: skid steer. A (speed m/s, turn rad/s) command becomes one wheel speed per side, sent to the
four wheel motors (velocity control, torque-limited), so the base moves only through wheel-ground
friction. Arm, wrist and fingers: velocity-commanded motors (the demonstrator's PID output), each
with the URDF's torque/force limit. The gripper is one "opening" degree of freedom: both fingers
move symmetrically, each at half the opening rate.
"""

from __future__ import annotations

import math

import numpy as np

from sas_pipe.data_files import data_path
from sas_pipe.robot.spangle.constants import (
    ARM_JOINTS,
    BASE_SPEED_LIMIT_M_S,
    BASE_TURN_LIMIT_RAD_S,
    FINGER_JOINTS,
    GRIPPER_SERVO_GAIN_PER_S,
    GRIPPER_VELOCITY_LIMIT_M_S,
    ROBOT_GROUP,
    WHEEL_JOINTS,
    WRIST_JOINT,
)

WHEEL_RADIUS_M = 0.07
TRACK_WIDTH_M = 0.35          # distance between the left and right wheel centres
WHEEL_WIDTH_M = 0.04
ROBOT_HALF_WIDTH_M = TRACK_WIDTH_M / 2 + WHEEL_WIDTH_M / 2   # the wheels' outer faces, 0.195 m
BASE_HEIGHT_M = 0.09          # base_link above the floor when resting on its wheels
WHEEL_TORQUE_NM = 6.0
ALL_JOINTS: tuple[str, ...] = WHEEL_JOINTS + ARM_JOINTS + (WRIST_JOINT,) + FINGER_JOINTS
ARM_DOF: tuple[str, ...] = ARM_JOINTS + (WRIST_JOINT,)
# Arm geometry the demonstrator's inverse kinematics uses (metres, from the URDF).
SHOULDER_IN_BASE_M = (0.10, 0.0, 0.28)   # shoulder pitch axis in base_link
UPPER_ARM_M = 0.32
FOREARM_M = 0.22                         # elbow to wrist roll joint
GRASP_FROM_WRIST_M = 0.10                # wrist roll joint to the point between the finger pads
FINGER_LENGTH_M = 0.06
SENSOR_LINKS = {"upper_arm": "upper_arm", "forearm": "forearm", "wrist": "wrist",
                "finger_left": "finger_left_link", "finger_right": "finger_right_link"}


class Robot:
    """Spangle loaded into a client at a start pose (x, y in m, yaw in rad).

    mask: the collision mask of every link (ROBOT_MASK: the rays skip the robot; 0xFFFF, as
    the recorder builds it; constants.py, "collision groups")."""

    def __init__(self, client, x: float, y: float, yaw: float,
                 arm_start_rad: np.ndarray | None = None, mask: int = 0xFFFF):
        p = self.p = client
        self.urdf_path = data_path("spangle.urdf")
        self.body = p.loadURDF(str(self.urdf_path), [x, y, BASE_HEIGHT_M + 0.005],
                               p.getQuaternionFromEuler([0, 0, yaw]))
        self.joint: dict[str, int] = {}
        self.link: dict[str, int] = {}
        self.limits: dict[str, tuple[float, float, float, float]] = {}
        for j in range(p.getNumJoints(self.body)):
            info = p.getJointInfo(self.body, j)
            self.joint[info[1].decode()] = j
            self.link[info[12].decode()] = j
            self.limits[info[1].decode()] = (info[8], info[9], info[10], info[11])
        self.link["base_link"] = -1
        self.joint_ids = [self.joint[n] for n in ALL_JOINTS]
        # the motors' joint ids and forces, looked up once (commanded every control step)
        self._wheel_ids = [self.joint[n] for n in WHEEL_JOINTS]
        self._wheel_torques = (WHEEL_TORQUE_NM,) * len(WHEEL_JOINTS)
        self._arm_motors = [(self.joint[n], self.limits[n][2]) for n in ARM_DOF]
        self._finger_motors = [(self.joint[n], self.limits[n][2]) for n in FINGER_JOINTS]
        self._finger_ids = [self.joint[n] for n in FINGER_JOINTS]
        self._arm_finger_ids = [j for j, _ in self._arm_motors + self._finger_motors]
        self._arm_finger_forces = [f for _, f in self._arm_motors + self._finger_motors]
        for name in WHEEL_JOINTS:
            p.changeDynamics(self.body, self.joint[name], lateralFriction=1.0,
                             rollingFriction=0.0, spinningFriction=0.0)
        for name in FINGER_JOINTS:
            p.changeDynamics(self.body, self.joint[name], lateralFriction=1.2)
        # Rays (sonar, beam) must not see the robot itself: it gets a collision group of its
        # own (ROBOT_GROUP) that still collides with everything; the rays drop its hits (or,
        # with mask=ROBOT_MASK, skip its links before testing them).
        for link in [-1] + list(range(p.getNumJoints(self.body))):
            p.setCollisionFilterGroupMask(self.body, link, ROBOT_GROUP, mask)
        if arm_start_rad is not None:   # start with the arm stowed, not stretched out
            for name, q in zip(ARM_DOF, arm_start_rad):
                p.resetJointState(self.body, self.joint[name], float(q))
        # PyBullet's default velocity motors would brake every joint: start them all at rest.
        self.command_base(0.0, 0.0)
        self.command_arm(np.zeros(4), 0.0)

    # --- actuation --------------------------------------------------------------------------
    def command_base(self, speed_m_s: float, turn_rad_s: float) -> tuple[float, float]:
        """Skid-steer: returns the (speed, turn) actually sent, after the limits."""
        v = clip_float(speed_m_s, -BASE_SPEED_LIMIT_M_S, BASE_SPEED_LIMIT_M_S)
        w = clip_float(turn_rad_s, -BASE_TURN_LIMIT_RAD_S, BASE_TURN_LIMIT_RAD_S)
        left = (v - w * TRACK_WIDTH_M / 2) / WHEEL_RADIUS_M
        right = (v + w * TRACK_WIDTH_M / 2) / WHEEL_RADIUS_M
        # one command for the four wheels: each gets the velocity motor setJointMotorControl2
        # gives it (the target, the default velocity gain 1.0, the torque limit)
        self.p.setJointMotorControlArray(self.body, self._wheel_ids, self.p.VELOCITY_CONTROL,
                                         targetVelocities=(left, right, left, right),
                                         forces=self._wheel_torques)
        return v, w

    def command_arm(self, arm_rad_s: np.ndarray, gripper_m_s: float) -> None:
        """Velocities for the 3 arm joints + wrist (rad/s) and the gripper opening rate (m/s)."""
        rates = [float(r) for r in (arm_rad_s.tolist() if isinstance(arm_rad_s, np.ndarray)
                                    else arm_rad_s)]
        if len(rates) != len(self._arm_motors):
            raise ValueError(f"command_arm takes {len(self._arm_motors)} arm rates "
                             f"({', '.join(ARM_DOF)}), got {len(rates)}")
        finger_rate = float(gripper_m_s) / 2
        # one command for the six motors: each gets the velocity motor setJointMotorControl2
        # gives it (the target, the default velocity gain 1.0, its force limit)
        self.p.setJointMotorControlArray(
            self.body, self._arm_finger_ids, self.p.VELOCITY_CONTROL,
            targetVelocities=rates + [finger_rate] * len(self._finger_ids),
            forces=self._arm_finger_forces)

    # --- state ------------------------------------------------------------------------------
    def joint_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, effort) of ALL_JOINTS (rad or m, rad/s or m/s, Nm or N)."""
        states = self.p.getJointStates(self.body, self.joint_ids)
        return (np.array([s[0] for s in states]), np.array([s[1] for s in states]),
                np.array([s[3] for s in states]))

    def arm_positions(self) -> np.ndarray:
        """The 3 arm joints and the wrist, rad."""
        return np.array([s[0] for s in self.p.getJointStates(
            self.body, [self.joint[n] for n in ARM_DOF])])

    def gripper_opening(self) -> float:
        """Distance between the finger pads, m."""
        return float(sum(s[0] for s in self.p.getJointStates(self.body, self._finger_ids)))

    def base_pose(self) -> tuple[np.ndarray, float]:
        """((x, y, z) of base_link, yaw) in the world."""
        pos, orn = self.p.getBasePositionAndOrientation(self.body)
        return np.asarray(pos), self.p.getEulerFromQuaternion(orn)[2]

    def link_frame(self, link_name: str):
        """(position, quaternion xyzw) of a link's URDF frame in the world."""
        idx = self.link[link_name]
        if idx == -1:
            return self.p.getBasePositionAndOrientation(self.body)
        s = self.p.getLinkState(self.body, idx, computeForwardKinematics=True)
        return s[4], s[5]

    def link_matrix(self, link_name: str) -> tuple[np.ndarray, np.ndarray]:
        pos, orn = self.link_frame(link_name)
        return np.asarray(pos), np.array(self.p.getMatrixFromQuaternion(orn)).reshape(3, 3)


def gripper_rate(setpoint_m: float, opening_m: float) -> float:
    """The gripper servo: opening rate (m/s) towards the set-point, within the rate limit (the
    demonstrator, the recorder's command noise and evaluate's actuator all drive it so)."""
    return clip_float(GRIPPER_SERVO_GAIN_PER_S * (setpoint_m - opening_m),
                      -GRIPPER_VELOCITY_LIMIT_M_S, GRIPPER_VELOCITY_LIMIT_M_S)


def clip_float(x: float, lo: float, hi: float) -> float:
    """float(np.clip(x, lo, hi)) of one number with float limits on Python floats, to the bit:
    NaN stays NaN and a tie (0.0, -0.0) keeps x, as np.clip's maximum-then-minimum does with
    scalar limits (a few clips every control step, where np.clip on a scalar costs many times
    the comparison)."""
    return min(max(float(x), lo), hi)


def wrap_angle(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi

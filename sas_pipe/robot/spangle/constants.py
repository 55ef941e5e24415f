"""Spangle's names and numbers: its registry name, topics, frames, joints, limits, sensor
layout and colours. The recorder that writes a name and Spangle's abstraction library
(data/abstractions.toml) that reads it cannot drift apart: tests/robot checks the library's
parameters against these."""

from __future__ import annotations

from sas_pipe.constants import TOPIC_TF

ROBOT_NAME = "spangle"   # its registry name, written in every log's metadata record

# --- skill segments, in the order the demonstrator performs them --------------------------------
SEGMENTS: tuple[str, ...] = ("approach", "grasp", "turn", "reposition", "push", "traverse")

# --- MCAP topics (ROS 2 message types, ros2msg schemas, CDR encoding) ------------------------
TOPIC_CAMERA_LEFT_IMAGE = "/spangle/camera/left/image/compressed"
TOPIC_CAMERA_RIGHT_IMAGE = "/spangle/camera/right/image/compressed"
TOPIC_CAMERA_LEFT_INFO = "/spangle/camera/left/camera_info"
TOPIC_CAMERA_RIGHT_INFO = "/spangle/camera/right/camera_info"
TOPIC_SONAR = "/spangle/sonar"
TOPIC_JOINT_STATES = "/spangle/joint_states"
TOPIC_CMD_VEL = "/spangle/cmd_vel"
TOPIC_ARM_COMMAND = "/spangle/arm/command"
TOPIC_CONTACTS = "/spangle/contacts"
TOPIC_SEGMENT = "/spangle/segment"

# ROS 2 type of each topic (the schema name written to the log).
TOPIC_TYPES: dict[str, str] = {
    TOPIC_CAMERA_LEFT_IMAGE: "sensor_msgs/msg/CompressedImage",
    TOPIC_CAMERA_RIGHT_IMAGE: "sensor_msgs/msg/CompressedImage",
    TOPIC_CAMERA_LEFT_INFO: "sensor_msgs/msg/CameraInfo",
    TOPIC_CAMERA_RIGHT_INFO: "sensor_msgs/msg/CameraInfo",
    TOPIC_SONAR: "sensor_msgs/msg/LaserScan",
    TOPIC_JOINT_STATES: "sensor_msgs/msg/JointState",
    TOPIC_CMD_VEL: "geometry_msgs/msg/Twist",
    TOPIC_ARM_COMMAND: "sensor_msgs/msg/JointState",
    TOPIC_CONTACTS: "sas_pipe_msgs/msg/Contacts",
    TOPIC_SEGMENT: "sas_pipe_msgs/msg/Segment",
    TOPIC_TF: "tf2_msgs/msg/TFMessage",
}

# --- TF frames (all poses are published as world -> child) ---------------------------------------
FRAME_WORLD = "world"
FRAME_BASE = "base_link"
FRAME_DOOR = "door"
FRAME_HANDLE = "handle"
FRAME_WRIST = "wrist_marker"
FRAME_CAMERA_LEFT = "camera_left_optical"  # optical convention: z forward, x right, y down
FRAME_CAMERA_RIGHT = "camera_right_optical"

# --- joints, as named in /spangle/joint_states and /spangle/arm/command ------------------------
WHEEL_JOINTS: tuple[str, ...] = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")
ARM_JOINTS: tuple[str, ...] = ("shoulder_yaw", "shoulder_pitch", "elbow_pitch")
WRIST_JOINT = "wrist_roll"
FINGER_JOINTS: tuple[str, ...] = ("finger_left", "finger_right")
# /spangle/arm/command carries one entry per commanded arm degree of freedom, in this order;
# "gripper" is the symmetric finger opening command (both fingers move together).
ARM_COMMAND_NAMES: tuple[str, ...] = ARM_JOINTS + (WRIST_JOINT, "gripper")

# --- contact sensors, as named in /spangle/contacts --------------------------------------------
CONTACT_SENSORS: tuple[str, ...] = ("upper_arm", "forearm", "wrist", "finger_left", "finger_right")

# the stereo pair's sides, as option values and in topic names
CAMERA_SIDES: tuple[str, ...] = ("left", "right")

# --- Spangle's physical limits ------------------------------------------------------------------
# Shared by the robot model (the URDF must declare the same limits), the demonstrator (it must
# stay within them) and the abstraction programs (their declared column ranges come from here,
# never from data, so every demonstration is tiled by the same basis).
ARM_JOINT_LIMITS_RAD: dict[str, tuple[float, float]] = {
    "shoulder_yaw": (-1.5708, 1.5708),
    "shoulder_pitch": (-1.5708, 1.5708),
    "elbow_pitch": (-2.6, 2.6),
    "wrist_roll": (-3.1416, 3.1416),
}
GRIPPER_OPENING_LIMITS_M: tuple[float, float] = (0.0, 0.08)  # distance between the fingers
# Command limits: the arm is velocity-commanded (the PID's output), the base by speed and turn.
ARM_VELOCITY_LIMIT_RAD_S: dict[str, float] = {
    "shoulder_yaw": 1.0, "shoulder_pitch": 1.0, "elbow_pitch": 1.0, "wrist_roll": 1.5,
}
GRIPPER_VELOCITY_LIMIT_M_S = 0.05
# The gripper is commanded by its opening (a set-point in GRIPPER_OPENING_LIMITS_M); its servo
# turns the set-point into an opening rate, clip(gain * (set-point - opening)), within
# GRIPPER_VELOCITY_LIMIT_M_S: closed onto a handle (set-point 0) it keeps squeezing. Evaluate
# drives the gripper through it, as the demonstrator does (robot/robot.py gripper_rate).
GRIPPER_SERVO_GAIN_PER_S = 4.0
BASE_SPEED_LIMIT_M_S = 0.5
BASE_TURN_LIMIT_RAD_S = 1.0
SONAR_COUNT = 24
SONAR_MAX_RANGE_M = 5.0
CAMERA_WIDTH_PX = 160
CAMERA_HEIGHT_PX = 120

# --- collision groups (Bullet's broadphase filter) ---------------------------------------------
# Bullet puts static bodies in group 2 and moving ones in group 1 (DefaultFilter). PyBullet lets
# two bodies collide when either one's group is in the other's mask; a ray of rayTestBatch is cast
# as a body of group 1 and tests a body's shapes only if its group is in the ray's mask AND bit 1
# is in the body's mask. PyBullet's collisionFilterMask only drops hits after the shape tests, so
# the sonar's rays, which start inside the robot, test every one of its 16 links (most of the
# sonar's cost). An Episode with rays_skip_robot gives the robot ROBOT_MASK, without bit 1: the
# rays skip its links before testing them and hit what they hit before, and every contact pair
# is the one it was (each other body's mask has the robot's group). The recorder keeps the mask
# 0xFFFF: its logs' saved states (saveBullet) carry every body's filter bits.
RAY_GROUP = 1                # Bullet's DefaultFilter: moving bodies (the door), and every ray
STATIC_GROUP = 2             # Bullet's StaticFilter: the room's boxes
ROBOT_GROUP = 4
ROBOT_MASK = 0xFFFF & ~RAY_GROUP
RAY_MASK = RAY_GROUP | STATIC_GROUP   # the sensors' rays: everything but the robot

# --- colours that make the blob bindings findable by colour segmentation ---------------------
# Each is used by exactly one thing in the world (the recorder's models) and is what the blob
# program segments for (in HSV, with tolerance for shading). No other object may use these hues.
BLOB_COLOURS_RGB: dict[str, tuple[float, float, float]] = {
    "door": (0.10, 0.35, 0.90),    # blue door panel
    "handle": (0.95, 0.80, 0.05),  # yellow lever handle
    "wrist": (0.90, 0.10, 0.75),   # magenta marker on the wrist
}

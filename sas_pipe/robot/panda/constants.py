"""The Panda task's names: its skills, topics, frames, joints and the limits its
demonstrator and its library file share (data/panda_abstractions.toml repeats the joint names
and limits for the programs; tests/robot/panda checks they agree)."""

from __future__ import annotations

from sas_pipe import constants as C

ROBOT_NAME = "panda"
SKILLS = ("reach", "push", "retreat")

# every topic a log carries, all standard ROS 2 types (the skill label is a std_msgs/String)
TOPIC_JOINT_STATES = "/panda/joint_states"
TOPIC_ARM_COMMAND = "/panda/arm_command"
TOPIC_CAMERA_IMAGE = "/panda/camera/image/compressed"
TOPIC_CAMERA_INFO = "/panda/camera/camera_info"
TOPIC_SKILL = "/panda/skill"
TOPIC_TYPES: dict[str, str] = {
    TOPIC_SKILL: "std_msgs/msg/String",
    TOPIC_JOINT_STATES: "sensor_msgs/msg/JointState",
    TOPIC_ARM_COMMAND: "sensor_msgs/msg/JointState",
    C.TOPIC_TF: "tf2_msgs/msg/TFMessage",
    TOPIC_CAMERA_IMAGE: "sensor_msgs/msg/CompressedImage",
    TOPIC_CAMERA_INFO: "sensor_msgs/msg/CameraInfo",
}

FRAME_WORLD = "world"
FRAME_BASE = "panda_link0"
FRAME_HAND = "panda_grasptarget"     # the point between the closed fingertips: the pusher
FRAME_PUCK = "puck"
FRAME_TARGET = "target"
FRAME_CAMERA = "camera_optical"

URDF = "franka_panda/panda.urdf"     # in pybullet_data
ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
ALL_JOINTS = ARM_JOINTS + FINGER_JOINTS
# The demonstrator moves the fingertip point with three joints (base yaw, shoulder, elbow): a
# 3-DOF positioning arm; the other joints hold the home pose, the fingers stay shut.
DRIVEN_JOINTS = ("panda_joint1", "panda_joint2", "panda_joint4")
DRIVEN_VELOCITY_LIMIT_RAD_S = 1.0
HOME_RAD = (0.0, -0.35, 0.0, -2.3, 0.0, 1.95, 0.785)
ARM_LIMITS_RAD = ((-2.9671, 2.9671), (-1.8326, 1.8326), (-2.9671, 2.9671), (-3.1416, 0.0),
                  (-2.9671, 2.9671), (-0.0873, 3.8223), (-2.9671, 2.9671))   # panda.urdf's
JOINT_FORCE_N = 87.0
HAND_LINK = 11   # panda_grasptarget's link index

# the objects: blob colours (RGB in [0, 1]; the library's [sensors.blob] has the same)
PUCK_RGB = (0.90, 0.10, 0.10)
TARGET_RGB = (0.10, 0.80, 0.20)
HAND_RGB = (0.90, 0.10, 0.75)
DISTRACTOR_RGB = (0.10, 0.35, 0.90)
PUCK_RADIUS_M = 0.03
PUCK_HEIGHT_M = 0.05
PUCK_MASS_KG = 0.2
TARGET_RADIUS_M = 0.06   # wider than the puck: a ring of it stays in view under the puck

CAMERA_WIDTH_PX = 80
CAMERA_HEIGHT_PX = 80

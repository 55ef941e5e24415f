"""Which of Spangle's topics feeds each input role of the abstraction programs: featurize's
default topic config, and what a rollout's online featurizer reads."""

from sas_pipe.programs.program import (
    ROLE_ARM_COMMAND,
    ROLE_CAMERA,
    ROLE_CMD_VEL,
    ROLE_JOINT_STATES,
    ROLE_SEGMENT,
    ROLE_SONAR,
)
from sas_pipe.robot.spangle import constants as SC

# Spangle's topics. The camera role is the left camera (see sensors/blob.py for why one camera).
DEFAULT_TOPICS: dict[str, str] = {
    ROLE_SEGMENT: SC.TOPIC_SEGMENT,
    ROLE_JOINT_STATES: SC.TOPIC_JOINT_STATES,
    ROLE_SONAR: SC.TOPIC_SONAR,
    ROLE_CAMERA: SC.TOPIC_CAMERA_LEFT_IMAGE,
    ROLE_CMD_VEL: SC.TOPIC_CMD_VEL,
    ROLE_ARM_COMMAND: SC.TOPIC_ARM_COMMAND,
}

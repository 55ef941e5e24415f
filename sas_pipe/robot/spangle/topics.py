"""Which of Spangle's topics feeds each input role of the abstraction programs: featurize's
default topic config, and what a rollout's online featurizer reads."""

from sas_pipe import constants as C
from sas_pipe.programs.program import (
    ROLE_ARM_COMMAND,
    ROLE_CAMERA,
    ROLE_CMD_VEL,
    ROLE_JOINT_STATES,
    ROLE_SEGMENT,
    ROLE_SONAR,
)

# Spangle's topics. The camera role is the left camera (see sensors/blob.py for why one camera).
DEFAULT_TOPICS: dict[str, str] = {
    ROLE_SEGMENT: C.TOPIC_SEGMENT,
    ROLE_JOINT_STATES: C.TOPIC_JOINT_STATES,
    ROLE_SONAR: C.TOPIC_SONAR,
    ROLE_CAMERA: C.TOPIC_CAMERA_LEFT_IMAGE,
    ROLE_CMD_VEL: C.TOPIC_CMD_VEL,
    ROLE_ARM_COMMAND: C.TOPIC_ARM_COMMAND,
}

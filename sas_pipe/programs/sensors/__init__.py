"""The sensor programs (sigma): each module registers one program in `SENSORS`."""

from sas_pipe.programs.sensors import (  # noqa: F401  (import registers)
    arm,
    blob,
    blob_distance,
    grasped_arm,
    sonar_hole,
    sonar_object,
)

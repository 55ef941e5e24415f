"""The motor programs (tau): each module registers one program in `MOTORS`."""

from sas_pipe.programs.motors import arm, grasped_arm, navigation  # noqa: F401

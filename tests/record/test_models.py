"""The model files declare Spangle's limits from constants.py, and only primitive shapes."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from sas_pipe.data_files import data_path
from sas_pipe.robot.spangle import constants as SC


def _joints(name: str) -> dict[str, ET.Element]:
    root = ET.parse(data_path(name)).getroot()
    return {j.get("name"): j for j in root.iter("joint")}


def test_urdf_arm_limits_match_constants():
    joints = _joints("spangle.urdf")
    for name, (lo, hi) in SC.ARM_JOINT_LIMITS_RAD.items():
        lim = joints[name].find("limit")
        assert float(lim.get("lower")) == pytest.approx(lo)
        assert float(lim.get("upper")) == pytest.approx(hi)
        assert float(lim.get("velocity")) == pytest.approx(SC.ARM_VELOCITY_LIMIT_RAD_S[name])
        assert 0 < float(lim.get("effort")) <= 60   # a small arm's motors
    for name in SC.FINGER_JOINTS:
        lim = joints[name].find("limit")
        assert joints[name].get("type") == "prismatic"
        assert 2 * float(lim.get("upper")) == pytest.approx(SC.GRIPPER_OPENING_LIMITS_M[1])
        assert float(lim.get("lower")) == SC.GRIPPER_OPENING_LIMITS_M[0]
        assert 2 * float(lim.get("velocity")) == pytest.approx(SC.GRIPPER_VELOCITY_LIMIT_M_S)
    for name in SC.WHEEL_JOINTS:
        assert joints[name].get("type") == "continuous"


@pytest.mark.parametrize("name", ["spangle.urdf", "door.urdf"])
def test_primitive_shapes_only(name):
    root = ET.parse(data_path(name)).getroot()
    kinds = {g[0].tag for g in root.iter("geometry")}
    assert kinds <= {"box", "cylinder", "sphere"}

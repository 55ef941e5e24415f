"""The 3D scene's shapes from the log's model attachments: known answers from the URDFs."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from sas_pipe.report import recording as R
from sas_pipe.report.readback import component_values
from sas_pipe.report.scene import frame_shapes, link_shapes, room_shapes
from sas_pipe.robot.registry import ROBOTS
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing.report_log import ROOM_JSON

URDF = b"""<robot name="t">
  <material name="blue"><color rgba="0 0 1 1"/></material>
  <link name="panel">
    <inertial><origin xyz="0.1 -0.4 0.6" rpy="0 0 0"/><mass value="1"/></inertial>
    <visual><origin xyz="0.1 -0.4 0.6" rpy="0 0 0"/><geometry><box size="0.04 0.8 1.2"/></geometry>
      <material name="blue"/></visual>
    <visual><origin xyz="0.1 -0.4 1.6" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.2"/></geometry>
      <material name="inline"><color rgba="1 0 0 0.5"/></material></visual>
  </link>
</robot>"""


def test_link_shapes_in_the_urdf_frame():
    s = link_shapes(URDF, "panel", com_frame=False)
    np.testing.assert_allclose(s.box_centres, [[0.1, -0.4, 0.6]])
    np.testing.assert_allclose(s.box_half_sizes, [[0.02, 0.4, 0.6]])
    np.testing.assert_allclose(s.box_rgba, [[0, 0, 1, 1]])
    np.testing.assert_allclose(s.cyl_lengths, [0.2])
    np.testing.assert_allclose(s.cyl_radii, [0.05])
    np.testing.assert_allclose(s.cyl_rgba, [[1, 0, 0, 0.5]])
    axis = Rotation.from_quat(s.cyl_quats[0]).apply([0, 0, 1])
    np.testing.assert_allclose(axis, [1, 0, 0], atol=1e-12)  # pitched pi/2: along x


def test_link_shapes_in_the_centre_of_mass_frame():
    s = link_shapes(URDF, "panel", com_frame=True)
    np.testing.assert_allclose(s.box_centres, [[0.0, 0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(s.cyl_centres, [[0.0, 0.0, 1.0]], atol=1e-12)


def test_unknown_link_and_room():
    assert link_shapes(URDF, "nope", com_frame=False).empty
    room = room_shapes(ROOM_JSON)
    np.testing.assert_allclose(room.box_half_sizes, [[0.05, 0.7, 0.7], [2.0, 0.05, 0.7]])


def test_packaged_models_give_the_door_and_base():
    from sas_pipe.data_files import data_path

    shapes = frame_shapes({"model/door.urdf": data_path("door.urdf").read_bytes(),
                           "model/spangle.urdf": data_path("spangle.urdf").read_bytes()},
                          ROBOTS[SC.ROBOT_NAME].frame_models)
    assert set(shapes) == {SC.FRAME_BASE, SC.FRAME_DOOR, SC.FRAME_HANDLE, SC.FRAME_WRIST}
    door = shapes[SC.FRAME_DOOR]  # the panel, centred on its centre-of-mass frame
    assert len(door.box_centres) == 1
    np.testing.assert_allclose(door.box_centres[0], 0.0, atol=1e-9)


def test_recording_draws_room_and_door(reported_run):
    rec = reported_run[1].recording
    room = component_values(rec, f"{R.ROOM_ENTITY}/boxes", "Boxes3D:half_sizes", static=True)
    np.testing.assert_allclose(room[0], [[0.05, 0.7, 0.7], [2.0, 0.05, 0.7]])
    door = component_values(rec, f"/world/{SC.FRAME_DOOR}/model/boxes", "Boxes3D:half_sizes",
                            static=True)
    assert len(door[0]) == 1

"""The room: floor, walls, the door wall with its hinged door, the lever handle and the latch.

World frame: x points from the robot's start towards the door wall, z up, floor at z = 0.
The door wall is the plane x = wall_x (its inner face at wall_x - WALL_THICKNESS_M/2). The door
opens about a hinge on its +y edge, away from the robot (towards +x).

The latch lives in `World.update_latch`, called once per physics step: until the handle has been
turned to HANDLE_UNLATCH_RAD the hinge's motor holds the door shut (the bolt); once the handle
gets there a ratchet pawl holds it turned and the hinge only has a little friction, so the door
opens only if something pushes it. The handle itself is only ever moved by contact forces.
"""

from __future__ import annotations

import math
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sas_pipe.data_files import data_path

WALL_THICKNESS_M = 0.10
WALL_HEIGHT_M = 1.40
DOOR_WIDTH_M = 0.90          # clear width of the doorway
DOOR_THICKNESS_M = 0.04
DOOR_HEIGHT_M = 1.20
PANEL_GAP_M = 0.015          # gap between the panel's edges and the jambs
# The handle pivot from the panel's free edge. It puts the hub on the line the robot drives
# through the doorway (task.py traverse_line_y: its side 0.06 m off the latch-side jamb),
# so approach, grasp, push and traverse share one line: the push is then a straight drive with
# the arm held still, a navigation skill as in the paper (tests/record/test_task.py checks it).
HANDLE_FROM_EDGE_M = 0.23
PANEL_FROM_HINGE_M = 0.005   # the panel's hinge-side edge is this far off the hinge axis
HUB_LENGTH_M = 0.10          # the square hub sticks out of the panel this far into the room
HANDLE_UNLATCH_RAD = math.pi / 4
LATCH_RELEASE_RAD = HANDLE_UNLATCH_RAD - 0.01   # the bolt releases a little short of it
HANDLE_SPRING_NM = 0.3       # return spring on the handle until it is turned
HANDLE_PAWL_NM = 4.0         # ratchet pawl that holds the turned handle
LATCH_HOLD_NM = 5000.0       # the bolt: far above any push the robot can give
HINGE_FRICTION_NM = 1.5      # the unlatched door's hinge friction
ROOM_BACK_M = 1.6            # back wall behind the start
ROOM_HALF_WIDTH_M = 2.0
OUTSIDE_WALL_M = 2.8         # a far wall outside the door, so the sonar sees something there

FLOOR_RGBA = (0.42, 0.36, 0.30, 1.0)     # brown floor
WALL_RGBA = (0.78, 0.76, 0.72, 1.0)      # light grey walls
JAMB_RGBA = (0.40, 0.30, 0.22, 1.0)      # dark brown door frame


@dataclass(frozen=True)
class WorldLayout:
    """The per-seed placement of the door (all in world coordinates, metres)."""

    wall_x_m: float         # centre plane of the door wall
    door_y_m: float         # centre of the doorway along y
    handle_height_m: float  # the handle pivot's height

    @property
    def hinge_xy(self) -> tuple[float, float]:
        return (self.wall_x_m + DOOR_THICKNESS_M / 2, self.door_y_m + DOOR_WIDTH_M / 2)

    @property
    def panel_width_m(self) -> float:
        return DOOR_WIDTH_M - 2 * PANEL_GAP_M

    @property
    def hub_y_m(self) -> float:
        return self.hinge_xy[1] - handle_from_hinge_m()

    def to_dict(self) -> dict[str, float]:
        return {"wall_x_m": self.wall_x_m, "door_y_m": self.door_y_m,
                "handle_height_m": self.handle_height_m}


def handle_from_hinge_m() -> float:
    """The handle pivot's distance from the hinge axis along the closed panel."""
    return PANEL_FROM_HINGE_M + DOOR_WIDTH_M - 2 * PANEL_GAP_M - HANDLE_FROM_EDGE_M


def door_urdf_text(layout: WorldLayout) -> str:
    """data/door.urdf with the handle at this layout's height and HANDLE_FROM_EDGE_M from the
    panel's free edge (the panel is a fixed size)."""
    tree = ET.parse(data_path("door.urdf"))
    for joint in tree.getroot().iter("joint"):
        if joint.get("name") == "handle_joint":
            origin = joint.find("origin")
            x = origin.get("xyz").split()[0]
            origin.set("xyz", f"{x} {-handle_from_hinge_m():.6f} {layout.handle_height_m:.6f}")
    return ET.tostring(tree.getroot(), encoding="unicode") + "\n"


class World:
    """Builds the room in a PyBullet client and runs the latch logic.

    client: a pybullet_utils.bullet_client.BulletClient (one per demonstration).
    """

    def __init__(self, client, layout: WorldLayout):
        self.p = client
        self.layout = layout
        self.door_urdf = door_urdf_text(layout)
        self.static_bodies: list[int] = []
        self.boxes: list[dict] = []
        self._build_room()
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "door.urdf"
            path.write_text(self.door_urdf)
            hx, hy = layout.hinge_xy
            self.door = self.p.loadURDF(str(path), [hx, hy, 0.0], useFixedBase=True)
        self.hinge_joint, self.handle_joint = 0, 1
        self.panel_link, self.handle_link = 0, 1
        for body in self.static_bodies:  # the panel swings inside the frame; its stop is the limit
            for link in (-1, self.panel_link, self.handle_link):
                self.p.setCollisionFilterPair(body, self.door, -1, link, 0)
        self.p.changeDynamics(self.door, self.handle_link, lateralFriction=1.0)
        self.p.changeDynamics(self.door, self.panel_link, lateralFriction=0.6)
        self.latched = True
        self._apply_latch_motors()

    def room_description(self) -> dict:
        """The static room as primitive boxes (half extents, centre, rgba), for the log."""
        return {"layout": self.layout.to_dict(), "boxes": self.boxes,
                "frame": "world", "units": "m"}

    # --- construction -----------------------------------------------------------------------
    def _box(self, half: tuple[float, float, float], pos: tuple[float, float, float],
             rgba: tuple[float, ...], visual: bool = True) -> int:
        col = self.p.createCollisionShape(self.p.GEOM_BOX, halfExtents=half)
        # without a visual shape PyBullet would draw the collision shape; alpha 0 draws nothing
        vis = self.p.createVisualShape(self.p.GEOM_BOX, halfExtents=half,
                                       rgbaColor=rgba if visual else (0.0, 0.0, 0.0, 0.0))
        body = self.p.createMultiBody(0.0, col, vis, pos)
        self.static_bodies.append(body)
        self.boxes.append({"half_extents": list(half), "centre": list(pos), "rgba": list(rgba),
                           "drawn": "as is" if visual else
                           "from where the cameras' view of the floor starts, to the far wall"})
        return body

    def show_floor_from(self, x_m: float) -> None:
        """Start the drawn floor at world x = x_m (clamped to the room), up to the far wall."""
        x0 = min(max(x_m, -ROOM_BACK_M), self._floor_x1)
        self.p.resetBasePositionAndOrientation(
            self.floor_view, (x0 + self._floor_len / 2, 0.0, -0.05), (0.0, 0.0, 0.0, 1.0))

    def _build_room(self) -> None:
        lay = self.layout
        # The floor is a large collision box without a visual; what the cameras see of it is a
        # separate visual-only box (`floor_view`) that `show_floor_from` slides so that it starts
        # where the cameras' view of the floor starts. TinyRenderer's cost grows with the screen
        # extent of triangles, and a floor reaching behind the camera covers the whole screen
        # twice (2.5 ms of a 7.5 ms image); the picture is the same (tested pixel for pixel).
        self.floor = self._box((8.0, 8.0, 0.05), (lay.wall_x_m, 0.0, -0.05), FLOOR_RGBA,
                               visual=False)
        self._floor_x1 = lay.wall_x_m + OUTSIDE_WALL_M
        self._floor_len = self._floor_x1 + ROOM_BACK_M
        vis = self.p.createVisualShape(self.p.GEOM_BOX, rgbaColor=FLOOR_RGBA,
                                       halfExtents=(self._floor_len / 2, ROOM_HALF_WIDTH_M, 0.05))
        self.floor_view = self.p.createMultiBody(0.0, -1, vis, (0.0, 0.0, -0.05))
        self.show_floor_from(-ROOM_BACK_M)
        self.p.changeDynamics(self.floor, -1, lateralFriction=1.0)
        t, h = WALL_THICKNESS_M / 2, WALL_HEIGHT_M / 2
        y0, y1 = lay.door_y_m - DOOR_WIDTH_M / 2, lay.door_y_m + DOOR_WIDTH_M / 2
        w = ROOM_HALF_WIDTH_M
        # door wall: left and right of the doorway, and the lintel above it
        self._box((t, (y0 + w) / 2, h), (lay.wall_x_m, (y0 - w) / 2, h), WALL_RGBA)
        self._box((t, (w - y1) / 2, h), (lay.wall_x_m, (y1 + w) / 2, h), WALL_RGBA)
        lintel = (WALL_HEIGHT_M - DOOR_HEIGHT_M - 0.01) / 2
        self._box((t, DOOR_WIDTH_M / 2, lintel), (lay.wall_x_m, lay.door_y_m,
                                                  WALL_HEIGHT_M - lintel), JAMB_RGBA)
        # back and side walls of the room, and a far wall outside the door
        x_back = -ROOM_BACK_M
        depth = lay.wall_x_m - x_back
        self._box((t, w, h), (x_back, 0.0, h), WALL_RGBA)
        for side in (-1, 1):
            self._box((depth / 2, t, h), ((x_back + lay.wall_x_m) / 2, side * w, h), WALL_RGBA)
        self._box((t, w, h), (lay.wall_x_m + OUTSIDE_WALL_M, 0.0, h), WALL_RGBA)

    # --- state ------------------------------------------------------------------------------
    def door_angle(self) -> float:
        """Hinge angle in rad: 0 shut, positive open (away from the robot)."""
        return self.p.getJointState(self.door, self.hinge_joint)[0]

    def handle_angle(self) -> float:
        """Handle angle in rad: 0 at rest, HANDLE_UNLATCH_RAD turned (lever pushed down)."""
        return self.p.getJointState(self.door, self.handle_joint)[0]

    def update_latch(self) -> None:
        """Called every physics step: release the bolt once the handle reaches pi/4, less a
        margin (LATCH_RELEASE_RAD; `handle_angle`, read here without the call: 12 times a
        control step)."""
        if self.latched and (self.p.getJointState(self.door, self.handle_joint)[0]
                             >= LATCH_RELEASE_RAD):
            self.latched = False
            self._apply_latch_motors()

    def _apply_latch_motors(self) -> None:
        p = self.p
        if self.latched:
            # a stiff position hold (not just zero velocity) so solver drift cannot creep it open
            p.setJointMotorControl2(self.door, self.hinge_joint, p.POSITION_CONTROL,
                                    targetPosition=0.0, positionGain=1.0, velocityGain=1.0,
                                    force=LATCH_HOLD_NM)
            p.setJointMotorControl2(self.door, self.handle_joint, p.POSITION_CONTROL,
                                    targetPosition=0.0, positionGain=0.05,
                                    force=HANDLE_SPRING_NM)
        else:
            p.setJointMotorControl2(self.door, self.hinge_joint, p.VELOCITY_CONTROL,
                                    targetVelocity=0.0, force=HINGE_FRICTION_NM)
            p.setJointMotorControl2(self.door, self.handle_joint, p.POSITION_CONTROL,
                                    targetPosition=HANDLE_UNLATCH_RAD, positionGain=0.3,
                                    force=HANDLE_PAWL_NM)

    def panel_centre_pose(self):
        """(position, quaternion xyzw) of the door panel's centre (its centre of mass frame)."""
        s = self.p.getLinkState(self.door, self.panel_link, computeForwardKinematics=True)
        return s[0], s[1]

    def handle_pose(self):
        """(position, quaternion) of the handle's pivot (the handle joint's frame)."""
        s = self.p.getLinkState(self.door, self.handle_link, computeForwardKinematics=True)
        return s[4], s[5]

    def handle_grasp_point(self, depth_from_face_m: float) -> np.ndarray:
        """World point on the hub's axis, `depth_from_face_m` out from the panel's face."""
        pos, orn = self.handle_pose()
        # the handle's x axis points into the room: pos + rot[:, 0] * depth, value by value on
        # the pose's floats (the same operations as on the arrays; every approach goal test)
        r = self.p.getMatrixFromQuaternion(orn)   # row-major: the x axis is r[0], r[3], r[6]
        d = depth_from_face_m
        return np.array([pos[0] + r[0] * d, pos[1] + r[3] * d, pos[2] + r[6] * d])


def random_layout(rng: np.random.Generator, cfg) -> WorldLayout:
    """Door wall distance, door position along the wall and handle height for one seed."""
    return WorldLayout(
        wall_x_m=float(cfg.door_distance_m + rng.uniform(-1, 1) * cfg.door_distance_jitter_m),
        door_y_m=float(rng.uniform(-1, 1) * cfg.door_lateral_jitter_m),
        handle_height_m=float(cfg.handle_height_m + rng.uniform(-1, 1) * cfg.handle_height_jitter_m),
    )

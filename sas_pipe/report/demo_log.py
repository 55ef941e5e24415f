"""Read what the report shows from one demonstration's log into plain arrays.

The log is opened with `sas_pipe.logs.open_log` (a bare .mcap or a rosbag2 bag). Only the
channels the recording draws are decoded: both cameras (PNG bytes, not decoded: Rerun decodes
them in the viewer), their intrinsics, the sonar scans, the `/tf` poses and the segment labels.
Times are seconds since the log's start, which is simulation time (DESIGN.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sas_pipe import constants as C
from sas_pipe.errors import InputFileError
from sas_pipe.logs import Log, open_log
from sas_pipe.programs.program import ROLE_SEGMENT, ROLE_SONAR
from sas_pipe.robot.interface import ROBOT_KEY, Robot
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS

MODEL_PREFIX = "model/"  # attachments with the room and the URDFs (record's mcap_log)
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"


def log_robot(metadata: dict[str, str]) -> Robot:
    """The robot a log's metadata names (the default robot for a log naming none, or one not
    registered: a bag from elsewhere shows what it has of the default robot's topics)."""
    name = metadata.get(ROBOT_KEY) or DEFAULT_ROBOT
    return ROBOTS[name if name in ROBOTS else DEFAULT_ROBOT]


def camera_info_topic(robot: Robot, image_topic: str) -> str | None:
    """The CameraInfo topic beside a camera's image topic (image_transport's layout:
    <ns>/image/compressed and <ns>/camera_info), if the robot logs one."""
    ns = image_topic.rsplit("/image", 1)[0]
    topic = f"{ns}/camera_info"
    return topic if robot.topic_types.get(topic) == CAMERA_INFO_TYPE else None


@dataclass(frozen=True)
class CameraStream:
    """One camera: n frames.

    t_s: (n,) s. images: n encoded images (bytes, `media_type`). width_px/height_px and the
    intrinsic matrix k (3, 3), from the first CameraInfo (None when the log has none).
    """

    t_s: np.ndarray
    images: list[bytes]
    media_type: str
    width_px: int | None
    height_px: int | None
    k: np.ndarray | None
    frame_id: str = ""   # the images' header frame (the camera's /tf frame, if it has one)


@dataclass(frozen=True)
class SonarStream:
    """The sonar ring: n scans of m ranges.

    t_s: (n,) s. ranges_m: (n, m), +inf where a sonar had no echo. The i-th range points at
    angle_min_rad + i * angle_increment_rad, counter-clockwise from the base's forward axis.
    """

    t_s: np.ndarray
    ranges_m: np.ndarray
    angle_min_rad: float
    angle_increment_rad: float
    range_max_m: float


@dataclass(frozen=True)
class PoseTrack:
    """A frame's pose in `world` over time.

    t_s (n,) s, translation_m (n, 3), quaternion_xyzw (n, 4).
    """

    t_s: np.ndarray
    translation_m: np.ndarray
    quaternion_xyzw: np.ndarray


@dataclass(frozen=True)
class SegmentTrack:
    """The segment label each time it was published: t_s (n,) s, index (n,) int, names (n,)."""

    t_s: np.ndarray
    index: np.ndarray
    names: list[str]

    def changes(self) -> SegmentTrack:
        """Only the messages where the segment differs from the one before."""
        keep = [i for i in range(len(self.names)) if i == 0 or self.names[i] != self.names[i - 1]]
        return SegmentTrack(self.t_s[keep], self.index[keep], [self.names[i] for i in keep])


@dataclass(frozen=True)
class DemoLog:
    demo_id: str
    cameras: dict[str, CameraStream]
    sonar: SonarStream | None
    poses: dict[str, PoseTrack]
    segments: SegmentTrack
    metadata: dict[str, str] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)  # model/* files record attached
    # the log's robot's skills, in order, and its base frame (its first tracked frame)
    skills: tuple[str, ...] = ()
    base_frame: str | None = None
    camera_topics: dict[str, str] = field(default_factory=dict)   # camera name -> image topic
    # the log's robot: what the recording draws of it (its camera frames, its models' links,
    # its frames' blob colours)
    robot: Robot = field(default_factory=lambda: ROBOTS[DEFAULT_ROBOT])


def read_demo_log_file(path: str | Path, demo_id: str | None = None) -> DemoLog:
    """Read RUN/logs/<demo_id>.mcap (or a bag); a log that cannot be read is an InputFileError."""
    with open_log(path) as log:
        return read_demo_log(log, demo_id or log.demo_id)


def read_demo_log(log: Log, demo_id: str) -> DemoLog:
    """Read one demonstration from an open log (the topics of the robot its metadata names:
    its cameras, sonar, /tf and skill labels)."""
    robot = log_robot(log.metadata)
    image_topics = dict(robot.camera_topics)
    info_topics = {side: info for side, topic in image_topics.items()
                   if (info := camera_info_topic(robot, topic)) is not None}
    sonar_topic = robot.topics.get(ROLE_SONAR)
    segment_topic = robot.topics.get(ROLE_SEGMENT)
    topics = [*image_topics.values(), *info_topics.values(), sonar_topic, C.TOPIC_TF,
              segment_topic]
    topics = [t for t in topics if t is not None]
    camera_sides = tuple(image_topics)
    images: dict[str, list[tuple[float, bytes, str, str]]] = {s: [] for s in camera_sides}
    infos: dict[str, object] = {}
    sonar_t: list[float] = []
    sonar_r: list[np.ndarray] = []
    sonar_geom: tuple[float, float, float] | None = None
    tf: dict[str, list[tuple[float, tuple[float, ...], tuple[float, ...]]]] = {}
    seg: list[tuple[float, int, str]] = []
    image_side = {v: k for k, v in image_topics.items()}
    info_side = {v: k for k, v in info_topics.items()}

    for topic, t_ns, msg in log.messages(topics):
        t = t_ns * 1e-9
        if topic in image_side:
            fmt = (msg.format or "png").lower()
            images[image_side[topic]].append((t, bytes(msg.data), _media_type(fmt),
                                              str(msg.header.frame_id)))
        elif topic in info_side:
            infos.setdefault(info_side[topic], msg)
        elif topic == sonar_topic:
            sonar_t.append(t)
            sonar_r.append(np.asarray(msg.ranges, dtype=np.float64))
            if sonar_geom is None:
                sonar_geom = (float(msg.angle_min), float(msg.angle_increment),
                              float(msg.range_max))
        elif topic == C.TOPIC_TF:
            for tr in msg.transforms:
                tt, rot = tr.transform.translation, tr.transform.rotation
                tf.setdefault(tr.child_frame_id, []).append(
                    (t, (tt.x, tt.y, tt.z), (rot.x, rot.y, rot.z, rot.w)))
        elif topic == segment_topic:
            if hasattr(msg, "index"):   # a sas_pipe_msgs/Segment
                seg.append((t, int(msg.index), str(msg.name)))
            else:                       # a std_msgs/String naming the skill
                name = str(msg.data)
                seg.append((t, robot.skills.index(name) if name in robot.skills else -1, name))

    if not seg and not (tf or sonar_t or any(images.values())):
        raise InputFileError(f"log of {demo_id}", f"no messages on {segment_topic} nor on "
                             "any topic the recording shows; record the demonstration again "
                             "with `sas-pipe record`")
    # a log without the segment topic (another robot's) has no recorded labels: the
    # recording shows none, and the detected skills where the selection was made on them
    cameras = {}
    for side in camera_sides:
        if not images[side]:
            continue
        info = infos.get(side)
        cameras[side] = CameraStream(
            t_s=np.array([x[0] for x in images[side]], dtype=np.float64),
            images=[x[1] for x in images[side]],
            media_type=images[side][0][2],
            width_px=int(info.width) if info is not None else None,
            height_px=int(info.height) if info is not None else None,
            k=np.asarray(info.k, dtype=np.float64).reshape(3, 3) if info is not None else None,
            frame_id=images[side][0][3],
        )
    sonar = None
    if sonar_t:
        assert sonar_geom is not None
        n = max(len(r) for r in sonar_r)
        ranges = np.full((len(sonar_r), n), np.inf)
        for i, r in enumerate(sonar_r):
            ranges[i, : len(r)] = r
        sonar = SonarStream(np.asarray(sonar_t), ranges, *sonar_geom)
    poses = {
        frame: PoseTrack(
            t_s=np.array([x[0] for x in rows], dtype=np.float64),
            translation_m=np.array([x[1] for x in rows], dtype=np.float64),
            quaternion_xyzw=np.array([x[2] for x in rows], dtype=np.float64),
        )
        for frame, rows in tf.items()
    }
    metadata = dict(log.metadata)
    try:
        attachments = log.attachments(MODEL_PREFIX)
    except InputFileError:  # the models only add shapes to the 3D view
        attachments = {}
    return DemoLog(
        demo_id=demo_id,
        cameras=cameras,
        sonar=sonar,
        poses=poses,
        segments=SegmentTrack(np.array([x[0] for x in seg], dtype=np.float64),
                              np.array([x[1] for x in seg], dtype=np.int64),
                              [x[2] for x in seg]),
        metadata=metadata,
        attachments=attachments,
        skills=tuple(robot.skills),
        base_frame=robot.tracked_frames[0] if robot.tracked_frames else None,
        camera_topics=image_topics,
        robot=robot,
    )


def _media_type(fmt: str) -> str:
    # CompressedImage.format is e.g. "png" or "rgb8; png compressed bgr8" (image_transport).
    if "jpeg" in fmt or "jpg" in fmt:
        return "image/jpeg"
    return "image/png"

"""The export stage: a run's logs -> a LeRobot dataset (v3.0 layout), written with pyarrow.

`export(run_dir, out, cfg)` is the stage. Each log of RUN/logs/ is one episode; its frames are
the control steps (the messages of the clock stream, featurize's clock), each carrying the
latest message of every other stream at or before its time (featurize's hold-the-latest rule,
so the dataset holds what the programs read at each step). docs/export.md gives the mapping.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from sas_pipe import __version__
from sas_pipe.artifacts.run_robot import recorded_robot
from sas_pipe.errors import InputFileError, OutputWriteError
from sas_pipe.export.config import CAMERA_PREFIX, CLOCK_AUTO, ExportConfig, stream_types
from sas_pipe.fsutil import atomic_directory, check_directory_target
from sas_pipe.logs import lerobot as L
from sas_pipe.logs import open_log
from sas_pipe.logs.sources import LogSource, run_logs
from sas_pipe.runlock import locks_run

IMAGE_TYPE = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
# streams held per frame, and which of them a dataset must have
REQUIRED_STREAMS = ("joint_states",)


@dataclass
class ExportSummary:
    out: Path
    episodes: int = 0
    frames: int = 0
    features: list[str] = field(default_factory=list)
    lines: list[str] = field(default_factory=list)

    def line(self) -> str:
        return (f"export: {self.episodes} episode(s), {self.frames} frames, "
                f"{len(self.features)} features -> {self.out}")

    def item_lines(self) -> list[str]:
        return list(self.lines)


@dataclass
class Episode:
    """One log's frames: the log times (ns since its start) and, per stream, the message in
    force at each frame (None before the stream's first message)."""

    demo_id: str
    path: Path
    times: list[int]
    held: dict[str, list[Any]]
    metadata: dict[str, str]


def read_episode(src: LogSource, cfg: ExportConfig) -> Episode:
    """Replay one log as featurize does: a frame per clock message, taken once every message
    with the same log time has been applied."""
    topics = cfg.topics
    with open_log(src.path) as log:
        present = {s: t for s, t in topics.items() if log.counts.get(t)}
        for stream, topic in present.items():
            needs = stream_types(stream)
            if log.topics.get(topic) not in needs:
                raise InputFileError(src.path, f"{topic} is a {log.topics.get(topic)}; the "
                                     f"{stream} stream needs a {' or a '.join(needs)}: map "
                                     f"another topic with --topic {stream}=/topic")
        clock = cfg.clock
        if clock == CLOCK_AUTO:
            clock = "segment" if "segment" in present else "joint_states"
        for need in {*REQUIRED_STREAMS, clock}:
            if need not in present:
                raise InputFileError(src.path, f"no messages on {topics[need]} ({need}): the "
                                     f"export needs it; map it with --topic {need}=/topic")
        by_topic = {t: s for s, t in present.items()}
        clock_topic = topics[clock]
        latest: dict[str, Any] = {}
        times: list[int] = []
        held: dict[str, list[Any]] = {s: [] for s in present}
        pending: int | None = None

        def take(t_ns: int) -> None:
            times.append(t_ns)
            for s in present:
                held[s].append(latest.get(s))

        for topic, t_ns, msg in log.messages(list(by_topic)):
            if pending is not None and t_ns > pending:
                take(pending)
                pending = None
            latest[by_topic[topic]] = msg
            if topic == clock_topic:
                pending = t_ns
        if pending is not None:
            take(pending)
        metadata = dict(log.metadata)
    return Episode(src.demo_id, src.path, times, held, metadata)


# --- per-stream layout: the features a stream becomes and its columns ------------------------

def _floats(values: Any) -> list[float]:
    return [float(v) for v in (values.tolist() if hasattr(values, "tolist") else values)]


def _first(ep: Episode, stream: str) -> Any:
    msgs = ep.held.get(stream) or []
    return next((m for m in msgs if m is not None), None)


def _missing(ep: Episode, stream: str, topic: str) -> InputFileError:
    return InputFileError(ep.path, f"frame 0 (t={ep.times[0] / 1e9:.3f} s) has no {stream} "
                          f"message yet ({topic}'s first message comes after the first step); "
                          "a LeRobot frame needs every feature")


@dataclass
class Layout:
    """The features of the dataset (info.json) and how to fill each from an episode; fixed by
    the first episode, checked against every other."""

    features: dict[str, dict[str, Any]]
    streams: tuple[str, ...]
    joint_names: tuple[str, ...] = ()
    joint_fields: tuple[str, ...] = ()
    arm_names: tuple[str, ...] = ()
    arm_fields: tuple[str, ...] = ()
    contact_names: tuple[str, ...] = ()
    tf_frames: tuple[str, ...] = ()
    sonar_geometry: dict[str, float] = field(default_factory=dict)
    sonar_count: int = 0
    image_shapes: dict[str, list[int]] = field(default_factory=dict)


def _vector(dtype: str, names: Sequence[str], info: Mapping[str, Any] | None = None
            ) -> dict[str, Any]:
    out: dict[str, Any] = {"dtype": dtype, "shape": [len(names)], "names": list(names)}
    if info:
        out["info"] = dict(info)
    return out


def _scalar(dtype: str) -> dict[str, Any]:
    return {"dtype": dtype, "shape": [1], "names": None}


def _geometry(msg: Any) -> dict[str, float]:
    return {g: float(getattr(msg, g)) for g in L.SONAR_GEOMETRY}


def plan_layout(ep: Episode, cfg: ExportConfig) -> Layout:
    """The dataset's features from the first episode's first messages."""
    features: dict[str, dict[str, Any]] = {
        L.TIMESTAMP: _scalar("float32"), L.FRAME_INDEX: _scalar("int64"),
        L.EPISODE_INDEX: _scalar("int64"), L.INDEX: _scalar("int64"),
        L.TASK_INDEX: _scalar("int64"), L.LOG_TIME: _scalar("int64")}
    lay = Layout(features, tuple(ep.held))
    js = _first(ep, "joint_states")
    lay.joint_names = tuple(str(n) for n in js.name)
    lay.joint_fields = tuple(f for f, key in (("position", L.STATE), ("velocity", L.VELOCITY),
                                               ("effort", L.EFFORT))
                             if len(getattr(js, f)) == len(lay.joint_names))
    if "position" not in lay.joint_fields:
        raise InputFileError(ep.path, f"{cfg.topics['joint_states']}: a position for every "
                             "joint is needed (observation.state)")
    for f, key in (("position", L.STATE), ("velocity", L.VELOCITY), ("effort", L.EFFORT)):
        if f in lay.joint_fields:
            features[key] = _vector("float64", lay.joint_names)
    if "sonar" in ep.held:
        scan = _first(ep, "sonar")
        lay.sonar_geometry, lay.sonar_count = _geometry(scan), len(scan.ranges)
        features[L.SONAR] = _vector(
            "float32", [f"sonar_{i:02d}" for i in range(lay.sonar_count)],
            {**lay.sonar_geometry, "frame_id": str(getattr(scan.header, "frame_id", ""))})
        features[L.SONAR_ECHO] = _vector(
            "float32", [f"sonar_{i:02d}" for i in range(lay.sonar_count)],
            {"values": {"1": "a reading", "0": "+inf: nothing within range_max (the range "
                        "column holds range_max)", "-1": "-inf: too close (the range column "
                        "holds range_min)"}})
    for side in _cameras(lay.streams):
        stream = CAMERA_PREFIX + side
        if stream in ep.held:
            image = _first(ep, stream)
            decoded = cv2.imdecode(np.frombuffer(bytes(image.data), np.uint8),
                                   cv2.IMREAD_UNCHANGED)
            if decoded is None:
                raise InputFileError(ep.path, f"{cfg.topics[stream]}: the first image does "
                                     "not decode")
            h, w = decoded.shape[:2]
            c = 1 if decoded.ndim == 2 else decoded.shape[2]
            lay.image_shapes[side] = [h, w, c]
            features[L.IMAGES + side] = {"dtype": "image", "shape": [h, w, c],
                                         "names": ["height", "width", "channels"]}
            if cfg.video:
                features[L.IMAGES + side] = {**features[L.IMAGES + side], "dtype": "video",
                                             "shape": [h, w, 3], "info": {
                    "video.height": h, "video.width": w, "video.codec": L.VIDEO_CODEC,
                    "video.pix_fmt": L.VIDEO_PIX_FMT, "video.is_depth_map": False,
                    "video.fps": _fps(ep), "video.channels": 3, "has_audio": False}}
    action_names: list[str] = []
    if "cmd_vel" in ep.held:
        action_names += [f"cmd_vel.{f}" for f in L.TWIST_FIELDS]
    if "arm_command" in ep.held:
        arm = _first(ep, "arm_command")
        lay.arm_names = tuple(str(n) for n in arm.name)
        lay.arm_fields = tuple(f for f in ("position", "velocity", "effort")
                               if len(getattr(arm, f)) == len(lay.arm_names))
        action_names += [f"arm.{n}.{f}" for f in lay.arm_fields for n in lay.arm_names]
    if action_names:
        features[L.ACTION] = _vector("float64", action_names)
    if "contacts" in ep.held:
        contacts = _first(ep, "contacts")
        lay.contact_names = tuple(str(n) for n in contacts.name)
        features[L.CONTACTS] = _vector(
            "float64", ["gripper_touch", "gripper_beam",
                        *(f"in_contact.{n}" for n in lay.contact_names),
                        *(f"normal_force.{n}" for n in lay.contact_names)])
    if "tf" in ep.held:
        tf = _first(ep, "tf")
        lay.tf_frames = tuple(str(t.child_frame_id) for t in tf.transforms)
        features[L.TF] = _vector("float64", [f"{f}.{a}" for f in lay.tf_frames
                                             for a in ("x", "y", "z", "qx", "qy", "qz", "qw")])
    if "segment" in ep.held:
        features[L.SEGMENT] = _scalar("string")
        features[L.SEGMENT_INDEX] = _scalar("int64")
        features[L.PHASE] = _scalar("string")
        features[L.PHASE_INDEX] = _scalar("int64")
    return lay


def _cameras(streams: Iterable[str]) -> list[str]:
    """The camera names of the `camera_<name>` streams, in stream order."""
    return [s[len(CAMERA_PREFIX):] for s in streams if s.startswith(CAMERA_PREFIX)]


def _string_labels(labels: Sequence[str]) -> tuple[list[str], list[int]]:
    """std_msgs/String skill labels -> (segment, segment_index) per frame, as featurize reads
    them: the index counts the skills entered, 0 for the first, +1 whenever the name changes;
    an empty label is no skill ("", -1)."""
    names, indexes, current, visits = [], [], "", 0
    for name in labels:
        if name and name != current:
            current, visits = name, visits + 1
        elif not name:
            current = ""
        names.append(current)
        indexes.append(visits - 1 if current else -1)
    return names, indexes


def _check(ep: Episode, cond: bool, what: str) -> None:
    if not cond:
        raise InputFileError(ep.path, f"{what}, unlike the first episode's: one dataset has one "
                             "set of features; export such logs apart")


def episode_columns(ep: Episode, lay: Layout, cfg: ExportConfig, episode_index: int,
                    first_index: int) -> dict[str, pa.Array]:
    """One episode's data columns, in the layout's feature order."""
    n = len(ep.times)
    _check(ep, set(ep.held) == set(lay.streams),
           f"its streams are {', '.join(sorted(ep.held))}")
    for stream, msgs in ep.held.items():
        if msgs and msgs[0] is None:
            raise _missing(ep, stream, cfg.topics[stream])
    cols: dict[str, pa.Array] = {
        L.TIMESTAMP: pa.array([t / 1e9 for t in ep.times], pa.float32()),
        L.FRAME_INDEX: pa.array(range(n), pa.int64()),
        L.EPISODE_INDEX: pa.array([episode_index] * n, pa.int64()),
        L.INDEX: pa.array(range(first_index, first_index + n), pa.int64()),
        L.TASK_INDEX: pa.array([0] * n, pa.int64()),
        L.LOG_TIME: pa.array(ep.times, pa.int64()),
    }

    def matrix(rows: list[list[float]], dtype: pa.DataType, width: int) -> pa.Array:
        flat = np.asarray(rows, dtype=dtype.to_pandas_dtype()).reshape(-1)
        return pa.FixedSizeListArray.from_arrays(pa.array(flat, dtype), width)

    joints = ep.held["joint_states"]
    for m in joints:
        _check(ep, tuple(m.name) == lay.joint_names, f"{cfg.topics['joint_states']} names the "
               f"joints {', '.join(m.name)}")
    for f, key in (("position", L.STATE), ("velocity", L.VELOCITY), ("effort", L.EFFORT)):
        if f in lay.joint_fields:
            rows = [_floats(getattr(m, f)) for m in joints]
            _check(ep, all(len(r) == len(lay.joint_names) for r in rows),
                   f"{cfg.topics['joint_states']} lacks a {f} for some joint")
            cols[key] = matrix(rows, pa.float64(), len(lay.joint_names))
    if "sonar" in lay.streams:
        scans = ep.held["sonar"]
        for m in scans:
            _check(ep, _geometry(m) == lay.sonar_geometry and len(m.ranges) == lay.sonar_count,
                   f"{cfg.topics['sonar']}'s scan geometry (angles, range limits, count) varies")
        pairs = []
        for i, m in enumerate(scans):
            try:
                pairs.append(L.encode_ranges(m.ranges, lay.sonar_geometry["range_min"],
                                             lay.sonar_geometry["range_max"]))
            except ValueError as exc:
                raise InputFileError(ep.path, f"{cfg.topics['sonar']} at frame {i}: {exc}; "
                                     "a dataset's vectors hold numbers") from None
        cols[L.SONAR] = matrix([r for r, _ in pairs], pa.float32(), lay.sonar_count)
        cols[L.SONAR_ECHO] = matrix([e for _, e in pairs], pa.float32(), lay.sonar_count)
    for side in _cameras(lay.streams):
        if side in lay.image_shapes and not cfg.video:
            images = ep.held[CAMERA_PREFIX + side]
            cols[L.IMAGES + side] = pa.array(
                [{"bytes": bytes(m.data), "path": None} for m in images], IMAGE_TYPE)
    if L.ACTION in lay.features:
        rows = [[] for _ in range(n)]
        if "cmd_vel" in lay.streams:
            for row, m in zip(rows, ep.held["cmd_vel"]):
                row += [float(getattr(getattr(m, p), a)) for p, a in
                        (f.split(".") for f in L.TWIST_FIELDS)]
        if "arm_command" in lay.streams:
            for row, m in zip(rows, ep.held["arm_command"]):
                _check(ep, tuple(m.name) == lay.arm_names,
                       f"{cfg.topics['arm_command']} names {', '.join(m.name)}")
                for f in lay.arm_fields:
                    values = _floats(getattr(m, f))
                    _check(ep, len(values) == len(lay.arm_names),
                           f"{cfg.topics['arm_command']} lacks a {f} for some entry")
                    row += values
        cols[L.ACTION] = matrix(rows, pa.float64(), len(lay.features[L.ACTION]["names"]))
    if "contacts" in lay.streams:
        rows = []
        for m in ep.held["contacts"]:
            _check(ep, tuple(m.name) == lay.contact_names,
                   f"{cfg.topics['contacts']} names {', '.join(m.name)}")
            rows.append([float(m.gripper_touch), float(m.gripper_beam),
                         *_floats(m.in_contact), *_floats(m.normal_force)])
        cols[L.CONTACTS] = matrix(rows, pa.float64(), 2 + 2 * len(lay.contact_names))
    if "tf" in lay.streams:
        rows = []
        for m in ep.held["tf"]:
            frames = tuple(str(t.child_frame_id) for t in m.transforms)
            _check(ep, frames == lay.tf_frames, f"/tf carries the frames {', '.join(frames)}")
            row: list[float] = []
            for t in m.transforms:
                p, q = t.transform.translation, t.transform.rotation
                row += [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
            rows.append(row)
        cols[L.TF] = matrix(rows, pa.float64(), 7 * len(lay.tf_frames))
    if "segment" in lay.streams:
        segs = ep.held["segment"]
        if segs and not hasattr(segs[0], "index"):   # std_msgs/String skill labels
            names, indexes = _string_labels([str(m.data) for m in segs])
            cols[L.SEGMENT] = pa.array(names, pa.string())
            cols[L.SEGMENT_INDEX] = pa.array(indexes, pa.int64())
            cols[L.PHASE] = pa.array([""] * n, pa.string())
            cols[L.PHASE_INDEX] = pa.array([-1] * n, pa.int64())
        else:
            cols[L.SEGMENT] = pa.array([str(m.name) for m in segs], pa.string())
            cols[L.SEGMENT_INDEX] = pa.array([int(m.index) for m in segs], pa.int64())
            cols[L.PHASE] = pa.array([str(getattr(m, "phase", "")) for m in segs], pa.string())
            cols[L.PHASE_INDEX] = pa.array([int(getattr(m, "phase_index", -1)) for m in segs],
                                           pa.int64())
    return {k: cols[k] for k in lay.features if lay.features[k]["dtype"] != "video"}


# --- statistics (meta/stats.json), as LeRobot's compute_stats gives them ---------------------

class Stats:
    """Running min, max, sum, sum of squares and count per numeric feature."""

    def __init__(self) -> None:
        self.acc: dict[str, list[Any]] = {}

    def add(self, key: str, column: pa.Array) -> None:
        if pa.types.is_fixed_size_list(column.type):
            width = column.type.list_size
            values = np.asarray(column.values.to_numpy(zero_copy_only=False),
                                np.float64).reshape(-1, width)
        elif pa.types.is_integer(column.type) or pa.types.is_floating(column.type):
            values = np.asarray(column.to_numpy(zero_copy_only=False), np.float64)[:, None]
        else:
            return
        lo, hi = values.min(axis=0), values.max(axis=0)
        s, s2 = values.sum(axis=0), (values ** 2).sum(axis=0)
        if key not in self.acc:
            self.acc[key] = [lo, hi, s, s2, len(values)]
            return
        a = self.acc[key]
        a[0], a[1] = np.minimum(a[0], lo), np.maximum(a[1], hi)
        a[2], a[3], a[4] = a[2] + s, a[3] + s2, a[4] + len(values)

    def to_json(self) -> dict[str, dict[str, list[float]]]:
        out = {}
        for key, (lo, hi, s, s2, n) in self.acc.items():
            mean = s / n
            std = np.sqrt(np.maximum(s2 / n - mean ** 2, 0.0))
            out[key] = {"min": lo.tolist(), "max": hi.tolist(), "mean": mean.tolist(),
                        "std": std.tolist(), "count": [int(n)]}
        return out


# --- the dataset's files -------------------------------------------------------------------

class DataFiles:
    """data/chunk-XXX/file-YYY.parquet, a new file once one holds `limit_mb`."""

    def __init__(self, root: Path, limit_mb: float, chunks_size: int) -> None:
        self.root, self.limit, self.chunks_size = root, limit_mb * 1024 * 1024, chunks_size
        self.chunk = self.file = 0
        self.writer: pq.ParquetWriter | None = None
        self.path: Path | None = None
        self.bytes = 0

    def write(self, table: pa.Table) -> tuple[int, int]:
        if self.writer is not None and self.bytes >= self.limit:
            self.close()
            self.file += 1
            if self.file == self.chunks_size:
                self.chunk, self.file = self.chunk + 1, 0
        if self.writer is None:
            self.path = self.root / L.DATA_PATH.format(chunk_index=self.chunk,
                                                       file_index=self.file)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = pq.ParquetWriter(self.path, table.schema, compression="snappy")
        self.writer.write_table(table)   # one row group per episode, on disk once written
        self.bytes = self.path.stat().st_size
        return self.chunk, self.file

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


class VideoFiles:
    """videos/<key>/chunk-XXX/file-YYY.mp4 of one camera: every frame's image, losslessly
    (FFV1, BGRA), episodes one after another; a new file once one holds `limit_mb`."""

    def __init__(self, root: Path, key: str, fps: int, shape: Sequence[int], limit_mb: float,
                 chunks_size: int) -> None:
        self.root, self.key, self.fps = root, key, fps
        self.size = (int(shape[1]), int(shape[0]))
        self.limit, self.chunks_size = limit_mb * 1024 * 1024, chunks_size
        self.chunk = self.file = 0
        self.writer: cv2.VideoWriter | None = None
        self.path: Path | None = None
        self.frames = 0   # frames in the current file

    def write(self, ep: Episode, images: Sequence[Any]) -> dict[str, Any]:
        """One episode's frames; its metadata columns (file, from/to timestamps)."""
        if self.writer is not None and self.path is not None and (
                self.path.stat().st_size >= self.limit):
            self.close()
            self.file += 1
            if self.file == self.chunks_size:
                self.chunk, self.file = self.chunk + 1, 0
        if self.writer is None:
            self.path = self.root / L.VIDEO_PATH.format(video_key=self.key,
                                                        chunk_index=self.chunk,
                                                        file_index=self.file)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"FFV1"),
                                          self.fps, self.size)
            if not self.writer.isOpened():
                raise OutputWriteError(self.path, "OpenCV cannot write FFV1 video here (its "
                                       "FFmpeg lacks the encoder): export without --video")
            self.frames = 0
        start = self.frames
        last: tuple[int, np.ndarray] | None = None
        for m in images:
            if last is None or m.data is not last[0]:
                bgr = cv2.imdecode(np.frombuffer(bytes(m.data), np.uint8), cv2.IMREAD_COLOR)
                if bgr is None or (bgr.shape[1], bgr.shape[0]) != self.size:
                    raise InputFileError(ep.path, f"{self.key}: an image that does not "
                                         f"decode to {self.size[0]}x{self.size[1]}")
                last = (m.data, bgr)
            self.writer.write(last[1])
            self.frames += 1
        return {f"videos/{self.key}/chunk_index": self.chunk,
                f"videos/{self.key}/file_index": self.file,
                f"videos/{self.key}/from_timestamp": start / self.fps,
                f"videos/{self.key}/to_timestamp": self.frames / self.fps}

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self.writer = None


def _check_fixed_rate(ep: Episode, fps: int) -> None:
    """Video frames are found by time (from_timestamp + timestamp, within LeRobot's 1e-4 s):
    the frames must be at k / fps from t = 0."""
    for k, t in enumerate(ep.times):
        if abs(t / 1e9 - k / fps) > L.VIDEO_TOLERANCE_S:
            raise InputFileError(ep.path, f"frame {k} is at t={t / 1e9:.4f} s, not {k / fps:.4f} "
                                 f"s: video needs frames at a fixed {fps} Hz from t=0; export "
                                 "without --video (images)")


def _schema(lay: Layout) -> pa.Schema:
    kinds = {"float32": pa.float32(), "float64": pa.float64(), "int64": pa.int64(),
             "string": pa.string()}
    out = []
    for key, ft in lay.features.items():
        if ft["dtype"] == "video":   # in videos/, not in the data files
            continue
        if ft["dtype"] == "image":
            out.append(pa.field(key, IMAGE_TYPE))
        elif ft["shape"] == [1]:
            out.append(pa.field(key, kinds[ft["dtype"]]))
        else:
            out.append(pa.field(key, pa.list_(kinds[ft["dtype"]], ft["shape"][0])))
    return pa.schema(out)


def _hf_features(lay: Layout) -> dict[str, Any]:
    """The Hugging Face `datasets` features of the data files (their schema metadata, so that
    `datasets` reads the image columns as images without being told)."""
    out: dict[str, Any] = {}
    for key, ft in lay.features.items():
        if ft["dtype"] == "video":
            continue
        if ft["dtype"] == "image":
            out[key] = {"_type": "Image"}
        elif ft["shape"] == [1]:
            out[key] = {"dtype": ft["dtype"], "_type": "Value"}
        else:
            out[key] = {"feature": {"dtype": ft["dtype"], "_type": "Value"},
                        "length": ft["shape"][0], "_type": "List"}
    return out


def _write_json(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2) + "\n")


def write_dataset(root: Path, episodes: Iterable[Episode], cfg: ExportConfig,
                  summary: ExportSummary, source: Mapping[str, Any]) -> None:
    """The dataset at `root` (an empty directory) from `episodes` in order."""
    data = DataFiles(root, cfg.data_file_size_mb, L_CHUNKS_SIZE)
    videos: dict[str, VideoFiles] = {}
    stats = Stats()
    meta_rows: list[dict[str, Any]] = []
    lay: Layout | None = None
    schema: pa.Schema | None = None
    total = 0
    fps = None
    try:
        for index, ep in enumerate(episodes):
            if not ep.times:
                raise InputFileError(ep.path, "no frames (no messages on the clock stream)")
            if lay is None:
                lay = plan_layout(ep, cfg)
                schema = _schema(lay).with_metadata({b"huggingface": json.dumps(
                    {"info": {"features": _hf_features(lay)}}).encode()})
            fps = fps or _fps(ep)
            cols = episode_columns(ep, lay, cfg, index, total)
            video_meta: dict[str, Any] = {}
            if cfg.video:
                _check_fixed_rate(ep, fps)
                for side, shape in lay.image_shapes.items():
                    key = L.IMAGES + side
                    if key not in videos:
                        videos[key] = VideoFiles(root, key, fps, shape, VIDEO_FILE_SIZE_MB,
                                                 L_CHUNKS_SIZE)
                    video_meta.update(videos[key].write(ep, ep.held[f"camera_{side}"]))
            table = pa.table(cols, schema=schema)
            chunk, file = data.write(table)
            for key, col in cols.items():
                stats.add(key, col)
            n = len(ep.times)
            meta_rows.append({
                L.EPISODE_INDEX: index, L.EP_TASKS: [cfg.task], L.EP_LENGTH: n,
                L.EP_DATA_CHUNK: chunk, L.EP_DATA_FILE: file,
                L.EP_FROM: total, L.EP_TO: total + n,
                L.EP_META_CHUNK: 0, L.EP_META_FILE: 0,
                L.EP_DEMO_ID: ep.demo_id,
                L.EP_LOG_METADATA: json.dumps(ep.metadata, sort_keys=True), **video_meta})
            total += n
            summary.lines.append(f"  {ep.demo_id}: episode {index}, {n} frames")
    finally:
        data.close()
        for v in videos.values():
            v.close()
    if lay is None:
        raise InputFileError(root, "no logs to export")
    episodes_path = root / L.EPISODES_PATH.format(chunk_index=0, file_index=0)
    episodes_path.parent.mkdir(parents=True, exist_ok=True)
    video_fields = [(f"videos/{key}/{col}", kind) for key in videos
                    for col, kind in (("chunk_index", pa.int64()), ("file_index", pa.int64()),
                                      ("from_timestamp", pa.float64()),
                                      ("to_timestamp", pa.float64()))]
    pq.write_table(pa.Table.from_pylist(meta_rows, schema=pa.schema([
        (L.EPISODE_INDEX, pa.int64()), (L.EP_TASKS, pa.list_(pa.string())),
        (L.EP_LENGTH, pa.int64()), (L.EP_DATA_CHUNK, pa.int64()), (L.EP_DATA_FILE, pa.int64()),
        (L.EP_FROM, pa.int64()), (L.EP_TO, pa.int64()), (L.EP_META_CHUNK, pa.int64()),
        (L.EP_META_FILE, pa.int64()), (L.EP_DEMO_ID, pa.string()),
        (L.EP_LOG_METADATA, pa.string()), *video_fields])), episodes_path)
    # LeRobot reads tasks.parquet with pandas: the task text is the frame's index (its
    # pandas metadata says so), task_index its column
    tasks = pa.table({"task_index": pa.array([0], pa.int64()),
                      "task": pa.array([cfg.task], pa.string())})
    pandas_meta = {"index_columns": ["task"], "column_indexes": [], "columns": [
        {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
         "numpy_type": "int64", "metadata": None},
        {"name": "task", "field_name": "task", "pandas_type": "unicode",
         "numpy_type": "object", "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.0"}
    pq.write_table(tasks.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()}),
                   root / L.TASKS_PATH)
    _write_json(root / L.STATS_PATH, stats.to_json())
    info = {
        "codebase_version": L.CODEBASE_VERSION, "robot_type": cfg.robot_type,
        "total_episodes": len(meta_rows), "total_frames": total, "total_tasks": 1,
        "chunks_size": L_CHUNKS_SIZE, "data_files_size_in_mb": cfg.data_file_size_mb,
        "video_files_size_in_mb": VIDEO_FILE_SIZE_MB, "fps": fps,
        "splits": {"train": f"0:{len(meta_rows)}"}, "data_path": L.DATA_PATH,
        "video_path": L.VIDEO_PATH if videos else None, "features": lay.features,
        L.INFO_KEY: {"columns": L.applicable_columns(lay.features), "version": __version__, **source}}
    _write_json(root / L.INFO_PATH, info)
    summary.episodes, summary.frames, summary.features = len(meta_rows), total, list(lay.features)


L_CHUNKS_SIZE = 1000   # files per chunk (LeRobot's DEFAULT_CHUNK_SIZE)
VIDEO_FILE_SIZE_MB = 200   # LeRobot's DEFAULT_VIDEO_FILE_SIZE_IN_MB


def _fps(ep: Episode) -> int:
    """The frame rate: the log's control rate where its metadata says it, else the median step
    (LeRobot's fps is an integer)."""
    rate = ep.metadata.get("control_rate_hz")
    if rate:
        return round(float(rate))
    if len(ep.times) < 2:
        raise InputFileError(ep.path, "one frame only: no frame rate")
    step = float(np.median(np.diff(ep.times)))
    return max(1, round(1e9 / step))


@locks_run("export")
def export(run_dir: str | os.PathLike[str], out: str | os.PathLike[str],
           cfg: ExportConfig | None = None,
           logs: Sequence[str | os.PathLike[str]] = ()) -> ExportSummary:
    """RUN/logs/ and `logs` (files, bags or folders of them) -> a LeRobot dataset at `out`,
    one episode per log in id order, written whole or not at all (an existing `out` is an
    error unless cfg.overwrite)."""
    run_dir, out = Path(run_dir), Path(out)
    cfg = (cfg or ExportConfig()).for_robot(recorded_robot(run_dir))
    if (out.exists() or out.is_symlink()) and not cfg.overwrite:
        raise OutputWriteError(out, "exists; remove it or pass --overwrite to replace it")
    if out.resolve().is_relative_to(run_dir.resolve() / "logs"):
        raise OutputWriteError(out, "inside RUN/logs/, where it would be read as a log")
    check_directory_target(out)
    sources = run_logs(run_dir, logs)
    datasets = sorted({str(s.path) for s in sources if s.episode is not None})
    if datasets:
        raise InputFileError(datasets[0], "a LeRobot dataset: export writes datasets from "
                             "logs; it is one already")
    summary = ExportSummary(out)
    source = {"run": run_dir.resolve().name, "clock": cfg.clock,
              "topics": dict(cfg.topics)}
    with atomic_directory(out) as tmp:
        write_dataset(tmp, (read_episode(s, cfg) for s in sources), cfg, summary, source)
    return summary

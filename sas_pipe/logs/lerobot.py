"""LeRobot datasets (v3.0 layout) as logs: each episode one demonstration, its frames replayed
as the ROS 2 messages the abstraction programs read.

The layout (LeRobot's `LeRobotDataset` v3.0, which `sas-pipe export --format lerobot` writes):
`meta/info.json` (fps, features, paths), `meta/tasks.parquet`, `meta/episodes/chunk-*/file-*.parquet`
(one row per episode: its frame range and data file), `data/chunk-*/file-*.parquet` (one row per
frame: `episode_index`, `frame_index`, `index`, `timestamp`, `task_index` and the features).

Which columns feed which input is a column map (`COLUMN_KEYS` -> a column spec), by default the
one the dataset's own info.json carries under "sas_pipe" (sas-pipe's exports), else
`DEFAULT_COLUMNS` (sas-pipe's export layout); a user's entries replace single keys. A spec is a
feature key (`observation.sonar`: every entry of the vector) or a feature key with a name pattern
over the feature's `names` (`action[arm.{name}.velocity]`: the entries whose names match, `{name}`
the joint name the message carries; `action[cmd_vel.linear.x]`: one entry). A role is fed when
every feature its keys name is in the dataset; the others are absent from the log, as a topic
missing from a bag is.

Frames become messages at the frame's log time (the `log_time_ns` column where there is one,
which sas-pipe's exports write so that `t` survives exactly; else `timestamp`): one message per
fed role per frame, in time order, so featurize's step clock and its hold-the-latest rule work on
a dataset as on a log.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Self

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from sas_pipe.digests import file_digest
from sas_pipe.errors import InputFileError

CODEBASE_VERSION = "v3.0"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
EPISODES_DIR = "meta/episodes"
DATA_DIR = "data"
CHUNK_FILE = "chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
DATA_PATH = f"{DATA_DIR}/{CHUNK_FILE}"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
VIDEO_CODEC, VIDEO_PIX_FMT = "ffv1", "bgra"   # lossless: the blob programs see the same pixels
VIDEO_TOLERANCE_S = 1e-4   # LeRobotDataset's tolerance_s: a frame's time in its video
EPISODES_PATH = f"{EPISODES_DIR}/{CHUNK_FILE}"
INFO_KEY = "sas_pipe"   # sas-pipe's own entry in info.json: the column map, the source run

# The per-frame columns every LeRobot dataset has (LeRobot's DEFAULT_FEATURES).
TIMESTAMP, FRAME_INDEX, EPISODE_INDEX, INDEX, TASK_INDEX = (
    "timestamp", "frame_index", "episode_index", "index", "task_index")
LOG_TIME = "log_time_ns"   # sas-pipe's: the frame's log time since the log's start, exact
# Episode metadata columns (LeRobot's) and sas-pipe's own.
EP_LENGTH, EP_TASKS, EP_FROM, EP_TO = "length", "tasks", "dataset_from_index", "dataset_to_index"
EP_DATA_CHUNK, EP_DATA_FILE = "data/chunk_index", "data/file_index"
EP_META_CHUNK, EP_META_FILE = "meta/episodes/chunk_index", "meta/episodes/file_index"
EP_DEMO_ID, EP_LOG_METADATA = "demo_id", "log_metadata"

# Feature keys of sas-pipe's export (docs/export.md).
STATE, VELOCITY, EFFORT = "observation.state", "observation.velocity", "observation.effort"
SONAR, CONTACTS, TF = "observation.sonar", "observation.contacts", "observation.tf"
# A scan's non-finite ranges (REP 117: +inf nothing within range, -inf too close) are not
# LeRobot values (they break its normalisation): the range column holds range_max (range_min)
# there and this column says which: 1 a reading, 0 +inf, -1 -inf.
SONAR_ECHO = "observation.sonar_echo"
ECHO, NO_ECHO, TOO_CLOSE = 1.0, 0.0, -1.0
IMAGES = "observation.images."   # + the camera side
ACTION = "action"
SEGMENT, SEGMENT_INDEX, PHASE, PHASE_INDEX = "segment", "segment_index", "phase", "phase_index"

# Roles (the abstraction programs' inputs, sas_pipe.programs.program) and the ROS 2 type each
# one's messages have (the roles' contract: programs.program.ROLE_TYPES, which this layer may
# not import; tests/robot checks they agree).
ROLE_MSGTYPES: dict[str, str] = {
    "segment": "sas_pipe_msgs/msg/Segment",
    "joint_states": "sensor_msgs/msg/JointState",
    "sonar": "sensor_msgs/msg/LaserScan",
    "camera": "sensor_msgs/msg/CompressedImage",
    "cmd_vel": "geometry_msgs/msg/Twist",
    "arm_command": "sensor_msgs/msg/JointState",
}
TWIST_FIELDS = tuple(f"{p}.{a}" for p in ("linear", "angular") for a in "xyz")
SONAR_GEOMETRY = ("angle_min", "angle_max", "angle_increment", "time_increment", "scan_time",
                  "range_min", "range_max")

# Every key a column map may set: ROLE or ROLE.FIELD.
COLUMN_KEYS: tuple[str, ...] = (
    "segment.index", "segment.name", "segment.phase", "segment.phase_index",
    "joint_states.position", "joint_states.velocity", "joint_states.effort",
    "sonar.ranges", "sonar.echo", *(f"sonar.{g}" for g in SONAR_GEOMETRY),
    "camera",
    *(f"cmd_vel.{f}" for f in TWIST_FIELDS),
    "arm_command.position", "arm_command.velocity", "arm_command.effort",
)

DEFAULT_COLUMNS: dict[str, str] = {
    "segment.index": SEGMENT_INDEX,
    "segment.name": SEGMENT,
    "segment.phase": PHASE,
    "segment.phase_index": PHASE_INDEX,
    "joint_states.position": f"{STATE}[{{name}}]",
    "joint_states.velocity": f"{VELOCITY}[{{name}}]",
    "joint_states.effort": f"{EFFORT}[{{name}}]",
    "sonar.ranges": SONAR,
    "sonar.echo": SONAR_ECHO,
    "camera": f"{IMAGES}left",
    **{f"cmd_vel.{f}": f"{ACTION}[cmd_vel.{f}]" for f in TWIST_FIELDS},
    "arm_command.position": f"{ACTION}[arm.{{name}}.position]",
    "arm_command.velocity": f"{ACTION}[arm.{{name}}.velocity]",
    "arm_command.effort": f"{ACTION}[arm.{{name}}.effort]",
}
# Keys a role needs for it to be fed (the others of the role are optional).
REQUIRED_KEYS: dict[str, tuple[str, ...]] = {
    "segment": ("segment.index", "segment.name"),
    "joint_states": ("joint_states.position",),
    "sonar": ("sonar.ranges",),
    "camera": ("camera",),
    "cmd_vel": ("cmd_vel.linear.x", "cmd_vel.angular.z"),
    "arm_command": (),   # any one of its three fields
}
_SPEC = re.compile(r"^(?P<feature>[^\[\]]+)(\[(?P<pattern>[^\[\]]+)\])?$")


def is_dataset(path: Path) -> bool:
    """A LeRobot dataset directory (it has meta/info.json)."""
    return path.is_dir() and (path / INFO_PATH).is_file()


class ColumnMapError(ValueError):
    """A column map entry that is not one: its key, its spec, and what was expected."""

    def __init__(self, key: str, spec: str, expected: str) -> None:
        self.key, self.spec, self.expected = key, spec, expected
        super().__init__(f"{key} = {spec!r}: expected {expected}")


def check_columns(columns: Mapping[str, str]) -> dict[str, str]:
    """The column map's entries checked (known keys, well-formed specs); ColumnMapError naming
    the first bad entry."""
    out = {}
    for key, spec in columns.items():
        spec = str(spec)
        if key not in COLUMN_KEYS:
            raise ColumnMapError(key, spec, f"a key among {', '.join(COLUMN_KEYS)}")
        if key.startswith("sonar.") and key not in ("sonar.ranges", "sonar.echo"):
            try:
                float(spec)
            except ValueError:
                raise ColumnMapError(key, spec, "a number (the scan's geometry)") from None
        elif not _SPEC.match(spec):
            raise ColumnMapError(key, spec, "a feature key, optionally with a name pattern in "
                                 "brackets, e.g. 'action[arm.{name}.velocity]'")
        out[key] = spec
    return out


def read_info(root: Path) -> dict[str, Any]:
    """meta/info.json of a dataset; InputFileError if it is missing, not JSON, not v3.0."""
    path = Path(root) / INFO_PATH
    try:
        info = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputFileError(root, f"not a LeRobot dataset: no {INFO_PATH}") from None
    except (OSError, ValueError) as exc:
        raise InputFileError(path, f"does not read as JSON ({exc})") from None
    version = str(info.get("codebase_version", ""))
    if not version.startswith("v3."):
        raise InputFileError(path, f"codebase_version {version or 'missing'}: sas-pipe reads "
                             f"the LeRobot {CODEBASE_VERSION} layout; convert older datasets "
                             "with LeRobot's convert_dataset_v21_to_v30")
    if not isinstance(info.get("features"), dict) or not info.get("fps"):
        raise InputFileError(path, "has no features or no fps")
    return info


def read_episodes(root: Path) -> list[dict[str, Any]]:
    """The episodes' metadata rows (meta/episodes/*/*.parquet), by episode_index."""
    files = sorted((Path(root) / EPISODES_DIR).glob("*/*.parquet"))
    if not files:
        raise InputFileError(root, f"no episode metadata ({EPISODES_DIR}/chunk-*/file-*.parquet)")
    rows: list[dict[str, Any]] = []
    for f in files:
        try:
            table = pq.read_table(f, columns=None)
        except (OSError, pa.ArrowException) as exc:
            raise InputFileError(f, f"does not read as Parquet ({exc})") from None
        keep = [c for c in table.column_names if not c.startswith("stats/")]
        rows += table.select(keep).to_pylist()
    for row in rows:
        for col in (EPISODE_INDEX, EP_FROM, EP_TO):
            if col not in row:
                raise InputFileError(root, f"episode metadata lacks the column {col!r}")
    return sorted(rows, key=lambda r: r[EPISODE_INDEX])


def applicable_columns(features: Mapping[str, Any],
                       columns: Mapping[str, str] = DEFAULT_COLUMNS) -> dict[str, str]:
    """The entries of a column map that name columns `features` has (what an export writes
    into its info.json)."""
    return {k: v for k, v in columns.items()
            if (k.startswith("sonar.") and k not in ("sonar.ranges", "sonar.echo"))
            or _select(v, features, k, Path("."), strict=False) is not None}


def dataset_columns(info: Mapping[str, Any], given: Mapping[str, str] = ()) -> dict[str, str]:
    """The column map for a dataset: its own (info.json's "sas_pipe" entry) or DEFAULT_COLUMNS,
    with the `given` entries replacing single keys."""
    own = (info.get(INFO_KEY) or {}).get("columns")
    return {**(own if isinstance(own, dict) else DEFAULT_COLUMNS), **dict(given)}


def episode_demo_id(root: Path, row: Mapping[str, Any]) -> str:
    """An episode's demonstration id: its `demo_id` (sas-pipe's exports), else
    `<dataset name>-episode-<index>`."""
    demo = row.get(EP_DEMO_ID)
    return str(demo) if demo else f"{Path(root).resolve().name}-episode-{row[EPISODE_INDEX]:06d}"


def dataset_sources(root: Path) -> list[tuple[int, str]]:
    """(episode index, demo id) of every episode of the dataset at `root`."""
    read_info(root)
    return [(int(r[EPISODE_INDEX]), episode_demo_id(root, r)) for r in read_episodes(root)]


def episode_files(root: Path, row: Mapping[str, Any], info: Mapping[str, Any]) -> list[Path]:
    """The files an episode is read from: the dataset's meta files, the data file and the
    video files its metadata row names (every data file if it names none)."""
    root = Path(root)
    meta = sorted(p for p in (root / "meta").rglob("*") if p.is_file())
    if EP_DATA_CHUNK in row and EP_DATA_FILE in row:
        data = [root / DATA_PATH.format(chunk_index=int(row[EP_DATA_CHUNK]),
                                        file_index=int(row[EP_DATA_FILE]))]
    else:
        data = sorted((root / DATA_DIR).glob("*/*.parquet"))
    videos = []
    for key, ft in (info.get("features") or {}).items():
        chunk, file = row.get(f"videos/{key}/chunk_index"), row.get(f"videos/{key}/file_index")
        if ft.get("dtype") == "video" and chunk is not None and file is not None:
            videos.append(root / str(info.get("video_path") or VIDEO_PATH).format(
                video_key=key, chunk_index=int(chunk), file_index=int(file)))
    return [*meta, *(p for p in data + videos if p.is_file())]


def episode_digest(root: Path, episode: int, columns: Mapping[str, str]) -> str:
    """SHA-256 of what an episode reads from (`episode_files`: not the other episodes' data,
    so a dataset of many files is not hashed once per episode), the episode's index and the
    column map (a different map makes other messages)."""
    info = read_info(root)
    rows = {int(r[EPISODE_INDEX]): r for r in read_episodes(root)}
    files = episode_files(root, rows.get(int(episode), {}), info)
    h = hashlib.sha256(file_digest(root, files).encode())
    h.update(f"\0{episode}\0{json.dumps(dict(columns), sort_keys=True)}".encode())
    return h.hexdigest()


@dataclass(frozen=True)
class _Entries:
    """The entries of one feature a spec selects: the column, the indices, the names."""

    feature: str
    indices: tuple[int, ...] | None   # None: the whole column (a scalar or every entry)
    names: tuple[str, ...]


def _select(spec: str, features: Mapping[str, Any], key: str, where: Path,
            strict: bool = True) -> _Entries | None:
    """The entries `spec` names, None if its feature is not in the dataset; if the feature is
    there and the pattern matches none of its names, InputFileError (strict: an entry the
    user gave) or None (a default that does not apply)."""
    m = _SPEC.match(spec)
    assert m is not None  # check_columns
    feature, pattern = m["feature"], m["pattern"]
    if feature not in features:
        return None
    if pattern is None:
        return _Entries(feature, None, ())
    names = features[feature].get("names")
    if isinstance(names, dict):   # LeRobot's older {"motors": [...]} form
        names = next(iter(names.values()), None)
    if not isinstance(names, list) and not strict:
        return None
    if not isinstance(names, list):
        raise InputFileError(where, f"{key} = {spec!r}: feature {feature!r} has no entry names "
                             "in meta/info.json to match")
    regex = re.compile("^" + re.escape(pattern).replace(re.escape("{name}"), "(.+)") + "$")
    picked = [(i, (mm.group(1) if mm.groups() else str(n))) for i, n in enumerate(names)
              if (mm := regex.match(str(n)))]
    if not picked and not strict:
        return None
    if not picked:
        raise InputFileError(where, f"{key} = {spec!r}: no entry of {feature!r} matches "
                             f"(its names: {', '.join(map(str, names))})")
    return _Entries(feature, tuple(i for i, _ in picked), tuple(n for _, n in picked))


class LeRobotEpisode:
    """One episode of a LeRobot dataset, open as a log (the interface of logs.reader.Log that
    featurize uses: topics, counts, encodings, metadata, start_ns, messages(), close()).

    roles: role -> the topic its messages appear on (featurize's topic config; the default is
    `/lerobot/<role>`); columns: the column map (`dataset_columns`)."""

    def __init__(self, root: str | Path, episode: int, demo_id: str,
                 columns: Mapping[str, str] | None = None,
                 roles: Mapping[str, str] | None = None) -> None:
        self.path = Path(root)
        self.episode, self.demo_id = int(episode), demo_id
        info = read_info(self.path)
        self.fps = float(info["fps"])
        features: dict[str, Any] = info["features"]
        try:
            self.columns = check_columns(dataset_columns(info, columns or {}))
        except ValueError as exc:
            raise InputFileError(self.path, f"column map: {exc}") from None
        rows = {int(r[EPISODE_INDEX]): r for r in read_episodes(self.path)}
        if self.episode not in rows:
            raise InputFileError(self.path, f"no episode {self.episode} (episodes "
                                 f"{min(rows)}..{max(rows)})")
        row = rows[self.episode]
        try:
            self.metadata = {str(k): str(v) for k, v in
                             json.loads(row.get(EP_LOG_METADATA) or "{}").items()}
        except (ValueError, AttributeError):
            self.metadata = {}
        self.start_ns = 0
        self._entries: dict[str, _Entries] = {}
        for key, spec in self.columns.items():
            if key.startswith("sonar.") and key not in ("sonar.ranges", "sonar.echo"):
                continue
            found = _select(spec, features, key, self.path, strict=key in (columns or {}))
            if found is not None:
                self._entries[key] = found
        for key, e in self._entries.items():
            problem = _kind_problem(key, e, features[e.feature])
            if problem:
                raise InputFileError(self.path, f"{key} = {self.columns[key]!r}: {problem}; "
                                     "map another column with --lerobot-column")
        camera = self._entries.get("camera")
        self._video = (camera.feature if camera is not None
                       and features[camera.feature].get("dtype") == "video" else None)
        self._row = row
        self._info = info
        fed = [r for r in ROLE_MSGTYPES if self._feeds(r)]
        roles = dict(roles or {})
        self.roles = {r: roles.get(r, f"/lerobot/{r}") for r in fed}
        self.topics = {t: ROLE_MSGTYPES[r] for r, t in self.roles.items()}
        self.encodings = {t: "cdr" for t in self.topics}
        self._sonar = self._sonar_geometry(features)
        self._frames = self._read_frames(row, features)
        n = self._frames.num_rows
        self.counts = {t: n for t in self.topics}
        if "camera" in self.roles and n and self._video is None:
            images = self._frames.column(self._entries["camera"].feature)
            self.counts[self.roles["camera"]] = n - images.null_count

    def _feeds(self, role: str) -> bool:
        need = REQUIRED_KEYS[role]
        if not need:
            return any(k in self._entries for k in COLUMN_KEYS if k.startswith(f"{role}."))
        return all(k in self._entries for k in need)

    def _sonar_geometry(self, features: Mapping[str, Any]) -> dict[str, float]:
        """The scan's fixed fields: the column map's numbers, else the sonar feature's "info"
        in info.json, else LaserScan's zeros."""
        e = self._entries.get("sonar.ranges")
        own = (features[e.feature].get("info") or {}) if e is not None else {}
        out = {}
        for g in SONAR_GEOMETRY:
            value = self.columns.get(f"sonar.{g}", own.get(g, 0.0))
            out[g] = float(value)
        return out

    def _read_frames(self, row: Mapping[str, Any], features: Mapping[str, Any]) -> pa.Table:
        want = sorted({e.feature for e in self._entries.values()
                       if features[e.feature].get("dtype") != "video"} | {TIMESTAMP, FRAME_INDEX})
        if LOG_TIME in features:
            want.append(LOG_TIME)
        if EP_DATA_CHUNK in row and EP_DATA_FILE in row:
            files = [self.path / DATA_PATH.format(chunk_index=int(row[EP_DATA_CHUNK]),
                                                  file_index=int(row[EP_DATA_FILE]))]
        else:
            files = sorted((self.path / DATA_DIR).glob("*/*.parquet"))
        parts = []
        for f in files:
            try:
                table = pq.read_table(f, columns=[*want, EPISODE_INDEX],
                                      filters=[(EPISODE_INDEX, "=", self.episode)])
            except FileNotFoundError:
                raise InputFileError(f, "missing: the episode metadata names it") from None
            except (OSError, pa.ArrowException) as exc:
                raise InputFileError(f, f"does not read as this dataset's data ({exc})") from None
            parts.append(table)
        table = pa.concat_tables(parts) if parts else pa.table({})
        if table.num_rows:
            table = table.sort_by(FRAME_INDEX)
        expected = int(row[EP_TO]) - int(row[EP_FROM])
        if table.num_rows != expected:
            raise InputFileError(self.path, f"episode {self.episode} has {table.num_rows} frames "
                                 f"in {DATA_DIR}/ but its metadata says {expected}")
        return table

    def _times(self) -> list[int]:
        if LOG_TIME in self._frames.column_names:
            return [int(t) for t in self._frames.column(LOG_TIME).to_pylist()]
        return [round(float(t) * 1e9) for t in self._frames.column(TIMESTAMP).to_pylist()]

    def _values(self, key: str) -> list[Any] | None:
        """Per frame, the entries `key` selects (a list, or a scalar for a whole scalar
        column); None if the dataset has no such column."""
        e = self._entries.get(key)
        if e is None:
            return None
        col = self._frames.column(e.feature)
        if e.indices is None:
            return col.to_pylist()
        if pa.types.is_fixed_size_list(col.type) or pa.types.is_list(col.type):
            flat = col.combine_chunks()
            lists = np.asarray(flat.values.to_numpy(zero_copy_only=False))
            width = len(lists) // max(len(flat), 1)
            matrix = lists.reshape(len(flat), width)
            return list(matrix[:, list(e.indices)])
        raise InputFileError(self.path, f"{key}: feature {e.feature!r} is not a vector")

    def _joint_state(self, prefix: str, n: int) -> list[Any] | None:
        fields = ("position", "velocity", "effort")
        got = {f: self._values(f"{prefix}.{f}") for f in fields}
        present = [f for f in fields if got[f] is not None]
        if not present:
            return None
        names = self._entries[f"{prefix}.{present[0]}"].names
        for f in present[1:]:
            if self._entries[f"{prefix}.{f}"].names != names:
                raise InputFileError(self.path, f"{prefix}.{f} names the entries "
                                     f"{', '.join(self._entries[f'{prefix}.{f}'].names)}, "
                                     f"{prefix}.{present[0]} {', '.join(names)}: they must be "
                                     "the same joints in the same order")
        empty = np.zeros(0)
        name_list = list(names)
        return [SimpleNamespace(
            name=name_list,
            **{f: (np.asarray(got[f][i], dtype=np.float64) if got[f] is not None else empty)
               for f in fields}) for i in range(n)]

    def _messages_by_role(self) -> dict[str, list[Any]]:
        n = self._frames.num_rows
        out: dict[str, list[Any]] = {}
        if "segment" in self.roles:
            idx, name = self._values("segment.index"), self._values("segment.name")
            phase = self._values("segment.phase") or [""] * n
            pidx = self._values("segment.phase_index") or [-1] * n
            out["segment"] = [SimpleNamespace(index=int(_scalar(i)), name=str(_scalar(s)),
                                              phase=str(_scalar(p) or ""),
                                              phase_index=int(_scalar(q)))
                              for i, s, p, q in zip(idx, name, phase, pidx)]
        if "joint_states" in self.roles:
            out["joint_states"] = self._joint_state("joint_states", n)
        if "arm_command" in self.roles:
            out["arm_command"] = self._joint_state("arm_command", n)
        if "sonar" in self.roles:
            ranges = self._values("sonar.ranges")
            echoes = self._values("sonar.echo") or [None] * n
            g = self._sonar
            out["sonar"] = [SimpleNamespace(ranges=scan_ranges(r, e), intensities=np.zeros(0),
                                            **g) for r, e in zip(ranges, echoes)]
        if "cmd_vel" in self.roles:
            parts = {f: self._values(f"cmd_vel.{f}") for f in TWIST_FIELDS}

            def vec(kind: str, i: int) -> SimpleNamespace:
                return SimpleNamespace(**{a: float(_scalar(parts[f"{kind}.{a}"][i]))
                                          if parts[f"{kind}.{a}"] is not None else 0.0
                                          for a in "xyz"})
            out["cmd_vel"] = [SimpleNamespace(linear=vec("linear", i), angular=vec("angular", i))
                              for i in range(n)]
        if "camera" in self.roles and self._video is not None:
            out["camera"] = self._video_frames(n)
        elif "camera" in self.roles:
            images = self._values("camera")
            out["camera"] = [None if im is None else _image_message(im) for im in images]
        return out

    def _video_frames(self, n: int) -> list[SimpleNamespace]:
        """The episode's frames of the camera's video (its file and offset in the episode's
        metadata), each re-encoded as PNG: lossless, so a lossless video (FFV1, as sas-pipe
        writes) gives the programs the pixels of the images it was made from."""
        import cv2

        key, row = self._video, self._row
        try:
            path = self.path / str(self._info.get("video_path") or VIDEO_PATH).format(
                video_key=key, chunk_index=int(row[f"videos/{key}/chunk_index"]),
                file_index=int(row[f"videos/{key}/file_index"]))
            start = round(float(row[f"videos/{key}/from_timestamp"]) * self.fps)
        except KeyError as exc:
            raise InputFileError(self.path, f"episode {self.episode}: no {exc.args[0]} in its "
                                 "metadata, so its video cannot be found") from None
        capture = cv2.VideoCapture(str(path))
        try:
            if not capture.isOpened():
                raise InputFileError(path, "does not open as a video")
            capture.set(cv2.CAP_PROP_POS_FRAMES, start)
            out = []
            for i in range(n):
                ok, bgr = capture.read()
                if not ok:
                    raise InputFileError(path, f"episode {self.episode} ends at frame {i} of "
                                         f"{n} in this video")
                png = cv2.imencode(".png", bgr)[1]
                out.append(SimpleNamespace(format="png", data=png.reshape(-1)))
        finally:
            capture.release()
        return out

    def messages(self, topics: Iterable[str] | None = None, *, decoded: bool = True,
                 start_ns: int | None = None, stop_ns: int | None = None,
                 ) -> Iterator[tuple[str, int, Any]]:
        """(topic, ns since the episode's start, message) in time order, one message per fed
        role per frame (a frame without an image has no camera message)."""
        if not decoded:
            raise InputFileError(self.path, "a LeRobot episode has no raw CDR messages")
        chosen = [t for t in (self.topics if topics is None else topics) if t in self.topics]
        by_topic = {t: r for r, t in self.roles.items()}
        try:
            messages = self._messages_by_role()
        except (TypeError, ValueError, IndexError) as exc:
            raise InputFileError(self.path, f"episode {self.episode}: a column does not make "
                                 f"the message its input needs ({type(exc).__name__}: {exc})"
                                 ) from None
        streams = [(t, messages[by_topic[t]]) for t in chosen]
        for i, t_ns in enumerate(self._times()):
            if (start_ns is not None and t_ns < start_ns) or (stop_ns is not None
                                                               and t_ns >= stop_ns):
                continue
            for topic, msgs in streams:
                if msgs[i] is not None:
                    yield topic, t_ns, msgs[i]

    def attachments(self, prefix: str = "") -> dict[str, bytes]:
        return {}

    def close(self) -> None:
        pass

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_NUMERIC = ("float16", "float32", "float64", "int8", "int16", "int32", "int64", "uint8",
            "uint16", "uint32", "uint64", "bool")


def _kind_problem(key: str, e: _Entries, ft: Mapping[str, Any]) -> str:
    """'' if feature `ft` can feed column map key `key`, else what is wrong."""
    dtype, shape = str(ft.get("dtype")), list(ft.get("shape") or [])
    if key == "camera":
        return "" if dtype in ("image", "video") else f"a {dtype} feature, not an image or video"
    if key in ("segment.name", "segment.phase"):
        return "" if dtype == "string" else f"a {dtype} feature, not a string"
    if dtype not in _NUMERIC:
        return f"a {dtype} feature, not numbers"
    single = key.startswith(("cmd_vel.", "segment."))
    n = len(e.indices) if e.indices is not None else (shape[0] if len(shape) == 1 else 0)
    if single and n != 1:
        return f"selects {n} entries; one number is needed"
    if not single and (len(shape) != 1 or n < 1):
        return f"a feature of shape {shape}, not a vector"
    return ""


def scan_ranges(ranges: Any, echo: Any | None) -> np.ndarray:
    """A frame's sonar ranges as the scan had them: +inf / -inf back where `echo` says."""
    r = np.array(ranges)
    if echo is not None:
        e = np.asarray(echo)
        r[e == NO_ECHO] = np.inf
        r[e == TOO_CLOSE] = -np.inf
    return r


def encode_ranges(ranges: Any, range_min: float, range_max: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """A scan's ranges -> (finite ranges, echo), the inverse of `scan_ranges`; ValueError on
    a NaN range (REP 117's "no valid reading" has no place in a vector of numbers)."""
    r = np.array(ranges, dtype=np.float32)
    if np.isnan(r).any():
        raise ValueError("a NaN range")
    echo = np.full(r.shape, ECHO, dtype=np.float32)
    echo[r == np.inf], echo[r == -np.inf] = NO_ECHO, TOO_CLOSE
    r[r == np.inf], r[r == -np.inf] = np.float32(range_max), np.float32(range_min)
    return r, echo


def _scalar(value: Any) -> Any:
    """A per-frame value that LeRobot may store as a length-1 vector."""
    return value[0] if isinstance(value, (list, tuple, np.ndarray)) and len(value) == 1 else value


def _image_message(value: Any) -> SimpleNamespace:
    """An image feature's cell ({bytes, path}) -> a CompressedImage-like message."""
    data = value.get("bytes") if isinstance(value, dict) else value
    if data is None:
        raise ValueError("an image cell without bytes (a path-only image is not read)")
    fmt = "png" if bytes(data[:8]) == b"\x89PNG\r\n\x1a\n" else "jpeg"
    return SimpleNamespace(format=fmt, data=np.frombuffer(data, dtype=np.uint8))

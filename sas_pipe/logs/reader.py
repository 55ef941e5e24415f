"""Reading a log: one demonstration from a bare .mcap or a rosbag2 bag, through rosbags.

`open_log(path)` opens either kind: a bare MCAP file, or a rosbag2 directory (metadata.yaml plus
mcap or sqlite3 storage; a bag split into several files is one demonstration). Messages come
from rosbags' reader (MCAP chunks checked against their CRCs as they are read) in time order and
are decoded by the typestore of `sas_pipe.logs.types`, only for the topics asked for. Times are
given relative to the log's start (`Log.start_ns`), so a log on a real epoch and an old one on
simulation time read the same.

A bare MCAP file whose summary does not index every message (no message or chunk indexes, no
statistics, no summary at all, or not chunked) is read front to back instead
(`sas_pipe.logs.mcap_scan`); its metadata and attachments likewise wherever their indexes are
missing. A valid MCAP file with another profile than ros2, and a channel with another
serialization than CDR, are refused as such, not as damaged files.

What a log says about itself (`Log.metadata`): the `sas_pipe` metadata record of an MCAP file,
or, for a bag, its metadata.yaml `custom_data` entries `sas_pipe.<key>` (how rosbag2 carries
custom metadata) merged over any record in its MCAP storage files.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Self

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader
from rosbags.rosbag2 import reader as _rosbag2_reader
from rosbags.rosbag2 import storage_mcap as _storage_mcap
from rosbags.rosbag2 import storage_sqlite3 as _storage_sqlite3
from ruamel.yaml import YAML

from sas_pipe.constants import METADATA_NAME
from sas_pipe.errors import InputFileError
from sas_pipe.logs.lerobot import LeRobotEpisode
from sas_pipe.logs.mcap_scan import (
    ScannedMcap,
    attachment_records,
    messages_indexed,
    metadata_records,
    read_header_and_summary,
)
from sas_pipe.logs.types import store_for, typestore
from sas_pipe.logs.writer import START_TIME_KEY

BAG_METADATA = "metadata.yaml"
CUSTOM_PREFIX = f"{METADATA_NAME}."  # custom_data keys of a bag that carry sas_pipe metadata
ROS2_PROFILE = "ros2"
CDR = "cdr"  # the serialization of every ROS 2 rmw (rosbag2's serialization_format)


def _parse_each_qos_once(parse: Any) -> Any:
    """rosbags' parse_qos, remembering what each YAML text parsed to. rosbags parses every
    channel's offered_qos_profiles YAML with ruamel's pure-Python parser as it opens a log:
    15 ms of an MCAP log's open (11 channels; 2 different profiles), 6 % of its featurize.
    Qos values are immutable named tuples, so handing out the same ones is safe; a text that
    fails to parse is not remembered (it raises again)."""
    parsed: dict[str, tuple[Any, ...]] = {}

    def parse_qos(dcts: Any) -> list[Any]:
        if not isinstance(dcts, str):
            return parse(dcts)
        if dcts not in parsed:
            parsed[dcts] = tuple(parse(dcts))
        return list(parsed[dcts])

    parse_qos.__wrapped__ = parse  # type: ignore[attr-defined]
    return parse_qos


for _module in (_rosbag2_reader, _storage_mcap, _storage_sqlite3):
    if not hasattr(_module.parse_qos, "__wrapped__"):
        _module.parse_qos = _parse_each_qos_once(_module.parse_qos)


def is_bag(path: Path) -> bool:
    """A rosbag2 directory (it has a metadata.yaml)."""
    return path.is_dir() and (path / BAG_METADATA).is_file()


def storage_files(path: Path) -> list[Path]:
    """The files a log consists of: the .mcap itself, or a bag's metadata.yaml and storage."""
    if is_bag(path):
        return sorted(p for p in path.iterdir() if p.is_file())
    return [path]


def decode(msgtype: str, data: bytes | memoryview) -> Any:
    """One CDR message -> the typestore's message object (attribute access, arrays as numpy)."""
    return typestore().deserialize_cdr(data, msgtype)


def _first_line(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def broken(path: Path, exc: BaseException) -> InputFileError:
    return InputFileError(path, f"not a readable log ({_first_line(exc)}); it may be truncated "
                          "or corrupt: record it again")


def not_ros2(path: Path, profile: str) -> InputFileError:
    shown = f"profile {profile!r}" if profile else "no profile"
    return InputFileError(path, f"not a ROS 2 log ({shown}): sas-pipe reads MCAP files with "
                          f"the {ROS2_PROFILE!r} profile and CDR messages, as `ros2 bag record` "
                          "writes them")


def unsupported_serialization(path: Path, topics: Sequence[str], fmt: str) -> InputFileError:
    which = (f"channel {topics[0]} has" if len(topics) == 1
             else f"channels {', '.join(topics)} have")
    return InputFileError(path, f"{which} serialization format {fmt!r}, which sas-pipe does "
                          f"not decode: it reads {CDR!r} (ROS 2's rmw serialization); record "
                          "with a CDR rmw (e.g. rmw_fastrtps_cpp or rmw_cyclonedds_cpp)")


def _bag_serializations(path: Path) -> dict[str, str]:
    """topic -> serialization_format of a bag's metadata.yaml (rosbags refuses to open a bag
    with any other than cdr, without saying which topic); {} if it does not parse (rosbags
    then says why)."""
    try:
        info = YAML(typ="safe").load((path / BAG_METADATA).read_text())
        topics = info["rosbag2_bagfile_information"]["topics_with_message_count"]
        return {t["topic_metadata"]["name"]: str(t["topic_metadata"]["serialization_format"])
                for t in topics}
    except Exception:  # noqa: BLE001
        return {}


def _mcap_metadata(path: Path) -> dict[str, str]:
    """The sas_pipe metadata record of one MCAP file (rosbags' reader does not read metadata
    records)."""
    meta: dict[str, str] = {}
    for record in metadata_records(path):
        if record.name == METADATA_NAME:
            meta = dict(record.metadata)
    return meta


def finished_mcap_metadata(path: Path) -> tuple[dict[str, dict[str, str]] | None, str]:
    """(every metadata record of a bare MCAP file by name, "") if its writer finished it (the
    summary section, written last, is there), else (None, why not). record's check of its own
    logs before it adds to a run: it needs the summary section itself, which rosbags' reader
    does not expose."""
    try:
        with open(path, "rb") as stream:
            if make_reader(stream).get_summary() is None:
                return None, "it has no summary section (cut short)"
        return {m.name: dict(m.metadata) for m in metadata_records(Path(path))}, ""
    except Exception as exc:  # noqa: BLE001  (mcap raises many types for a damaged file)
        return None, f"it does not open ({type(exc).__name__}: {str(exc)[:80]})"


def bad_chunks(path: Path, start_ns: int) -> list[str]:
    """The time ranges (s since the log's start) of the chunks of an MCAP file that fail their
    CRC: rosbags' error says only "Chunk checksum mismatch", not where."""
    out = []
    with path.open("rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except (McapError, OSError, ValueError):
            return out
        for ci in summary.chunk_indexes if summary else ():
            f.seek(ci.chunk_start_offset)
            try:
                # The reader checks the chunk's CRC as it opens it for its first record.
                next(iter(StreamReader(f, skip_magic=True, validate_crcs=True).records))
                ok = True
            except Exception:  # noqa: BLE001  (a CRC or a framing error: either way, damaged)
                ok = False
            if not ok:
                lo, hi = ((t - start_ns) / 1e9 for t in (ci.message_start_time,
                                                         ci.message_end_time))
                out.append(f"{path.name}: the chunk of t={lo:.2f}-{hi:.2f} s")
    return out


class Log:
    """One open demonstration (use as a context manager, or call close()).

    topics: topic -> ROS 2 type; counts: topic -> message count; metadata: see the module
    docstring; start_ns: the log's start (the recording's start time in the metadata; 0 for a
    sas-pipe log written before it was recorded, whose times were simulation time; else the
    first message's time).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.demo_id = self.path.name if self.path.is_dir() else self.path.stem
        self._reader: Reader | None = None
        self._scan: ScannedMcap | None = None
        try:
            self._open()
        except InputFileError:
            raise
        except FileNotFoundError as exc:
            raise InputFileError(self.path, f"cannot open the log ({exc})") from None
        except PermissionError as exc:
            raise InputFileError(self.path, f"cannot open the log ({exc.strerror})") from None
        except Exception as exc:  # noqa: BLE001  (rosbags raises several types for bad files)
            raise broken(self.path, exc) from None
        try:
            if self._scan is not None:
                self.topics = dict(self._scan.topics)
                self.counts = dict(self._scan.counts)
                self.encodings = dict(self._scan.encodings)
            else:
                assert self._reader is not None
                self._connections = {c.topic: c for c in self._reader.connections}
                self.topics = {t: c.msgtype for t, c in self._connections.items()}
                self.counts = {t: info.msgcount for t, info in self._reader.topics.items()}
                self.encodings = {t: getattr(c.ext, "serialization_format", CDR)
                                  for t, c in self._connections.items()}
            self.metadata = self._metadata()
            self.start_ns = self._start()
        except InputFileError:
            self.close()
            raise
        except Exception as exc:  # noqa: BLE001
            self.close()
            raise broken(self.path, exc) from None

    def _open(self) -> None:
        """A bare MCAP file that its summary indexes fully, and a bag: rosbags' reader. Any
        other bare MCAP file: read front to back (ScannedMcap)."""
        bare = not self.path.is_dir()
        for f in self._mcap_files():
            header, summary = read_header_and_summary(f)
            if header is None:  # not an MCAP file: rosbags' error says why
                break
            if header.profile != ROS2_PROFILE:
                raise not_ros2(f, header.profile)
            if summary is False:  # a damaged summary section or footer: likewise
                break
            if bare and not messages_indexed(summary):
                self._scan = ScannedMcap(f)
                return
        if is_bag(self.path):
            formats = _bag_serializations(self.path)
            other = sorted(t for t, fmt in formats.items() if fmt != CDR)
            if other:
                raise unsupported_serialization(self.path, other, formats[other[0]])
        self._reader = Reader(self.path)
        self._reader.open()

    def _mcap_files(self) -> list[Path]:
        if not self.path.is_dir():
            return [self.path]
        return [p for p in storage_files(self.path) if p.suffix == ".mcap"]

    def _metadata(self) -> dict[str, str]:
        meta: dict[str, str] = {}
        for f in self._mcap_files():
            meta.update(_mcap_metadata(f))
        if is_bag(self.path) and self._reader is not None:
            custom = self._reader.storage.metadata.custom or {}
            meta.update({k[len(CUSTOM_PREFIX):]: str(v) for k, v in custom.items()
                         if k.startswith(CUSTOM_PREFIX)})
        return meta

    def _start(self) -> int:
        if START_TIME_KEY in self.metadata:
            return int(self.metadata[START_TIME_KEY])
        if self.metadata:
            return 0
        if self._scan is not None:
            return self._scan.start_time or 0
        assert self._reader is not None
        return int(self._reader.start_time) if self._reader.message_count else 0

    def messages(self, topics: Iterable[str] | None = None, *, decoded: bool = True,
                 start_ns: int | None = None, stop_ns: int | None = None,
                 ) -> Iterator[tuple[str, int, Any]]:
        """(topic, time since the log's start in ns, message) in time order, for `topics` only
        (all by default); decoded=False gives the raw CDR bytes. start_ns/stop_ns (relative,
        stop exclusive) bound the times read."""
        chosen = [t for t in (self.topics if topics is None else topics) if t in self.topics]
        if not chosen:
            return
        if decoded:
            for t in chosen:
                if self.encodings.get(t, CDR) != CDR:
                    raise unsupported_serialization(self.path, [t], self.encodings[t])
        t0 = self.start_ns
        lo = None if start_ns is None else t0 + start_ns
        hi = None if stop_ns is None else t0 + stop_ns
        if self._scan is not None:
            msgdefs = self._scan.msgdefs
            it = self._scan.messages(chosen, lo, hi)
        else:
            assert self._reader is not None
            conns = [self._connections[t] for t in chosen]
            msgdefs = {c.topic: getattr(c.msgdef, "data", None) for c in conns}
            it = ((c.topic, t, d) for c, t, d in self._reader.messages(conns, start=lo, stop=hi))
        # a log written with an older definition of one of our types decodes by its own
        stores = {t: store_for(self.topics[t], msgdefs.get(t)) for t in chosen}
        while True:
            try:
                topic, t_ns, data = next(it)
                msg = stores[topic].deserialize_cdr(data, self.topics[topic]) if decoded else data
            except StopIteration:
                return
            except Exception as exc:  # noqa: BLE001  (bad chunk CRC, truncated data, bad CDR)
                where = [c for f in self._mcap_files() for c in bad_chunks(f, t0)]
                if where:
                    raise InputFileError(self.path, f"damaged: {'; '.join(where)} fails its CRC "
                                         "check; record it again") from None
                raise broken(self.path, exc) from None
            yield topic, t_ns - t0, msg

    def attachments(self, prefix: str = "") -> dict[str, bytes]:
        """Attachments whose names start with `prefix` (MCAP storage only: rosbag2 has none)."""
        out: dict[str, bytes] = {}
        try:
            for path in self._mcap_files():
                out.update({a.name: bytes(a.data) for a in attachment_records(path)
                            if a.name.startswith(prefix)})
        except Exception as exc:  # noqa: BLE001  (mcap raises many types for a damaged file)
            raise broken(self.path, exc) from None
        return out

    def close(self) -> None:
        reader, self._reader = getattr(self, "_reader", None), None
        if reader is not None and reader.is_open:
            reader.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_log(path: Any, roles: Mapping[str, str] | None = None) -> Any:
    """Open a bare .mcap or a rosbag2 directory (a path, or a `LogSource`), or a LeRobot
    dataset's episode (a `LogSource` with an episode: a `LeRobotEpisode`, whose fed roles
    appear on the topics `roles` gives, role -> topic); InputFileError naming it if it cannot
    be read."""
    episode = getattr(path, "episode", None)
    if episode is not None:
        return LeRobotEpisode(path.path, episode, path.demo_id, dict(path.columns), roles)
    return Log(getattr(path, "path", path))

"""Which logs a stage reads: bare .mcap files, rosbag2 directories, or folders of them.

Each log is one demonstration; its id is its name (a file's stem, a bag directory's name), so
two logs with the same name would write the same feature table and are refused together.
Every stage that reads logs finds them here: `run_logs(RUN, extra)` (RUN/logs/ plus the paths
given with --logs), `logs_by_id(folder)` (e.g. RUN/evaluate/logs).

A LeRobot dataset directory (meta/info.json, `sas_pipe.logs.lerobot`) given with --logs is one
source per episode: its id is the episode's `demo_id` (sas-pipe's exports) or
`<dataset>-episode-<index>`, and `columns` says which of its columns feed which input.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from sas_pipe.constants import LOGS_DIR
from sas_pipe.digests import file_digest
from sas_pipe.errors import InputFileError, RunDirError
from sas_pipe.logs.lerobot import dataset_sources, episode_digest, is_dataset
from sas_pipe.logs.reader import is_bag, storage_files


@dataclass(frozen=True)
class LogSource:
    """A log: a file or bag at `path`, or episode `episode` of the LeRobot dataset at `path`
    (then `demo` is its id and `columns` the column map's entries given by the user)."""

    path: Path
    episode: int | None = None
    demo: str | None = None
    columns: tuple[tuple[str, str], ...] = ()

    @property
    def demo_id(self) -> str:
        if self.demo is not None:
            return self.demo
        return self.path.name if self.path.is_dir() else self.path.stem

    @property
    def name(self) -> str:
        """How a batch names the log in its failures: the file, or the dataset's episode."""
        if self.episode is None:
            return self.path.name
        return f"{self.path.name}#episode-{self.episode}"

    @property
    def size(self) -> int:
        """Bytes of every file of the log (a bag's metadata and storage files)."""
        return sum(p.stat().st_size for p in storage_files(self.path))

    @property
    def digest(self) -> str:
        """SHA-256 of the log's content (a bag's metadata and storage files; a dataset
        episode's files, index and column map): what featurize compares to decide that a
        table is up to date (not sizes or times)."""
        if self.episode is not None:
            return episode_digest(self.path, self.episode, dict(self.columns))
        return file_digest(self.path, storage_files(self.path) if self.path.is_dir() else None)


def logs_in(folder: Path) -> list[LogSource]:
    """The logs directly inside `folder`: *.mcap files and bag directories, by name."""
    found = [p for p in folder.iterdir()
             if (p.is_file() and p.suffix == ".mcap") or is_bag(p)]
    return [LogSource(p) for p in sorted(found)]


def expand(path: Path) -> list[LogSource]:
    """A path given by the user -> its logs; InputFileError if it holds none."""
    if not path.exists():
        raise InputFileError(path, "no such file or directory")
    if path.is_file():
        if path.suffix != ".mcap":
            raise InputFileError(path, "not a log: expected a .mcap file, a rosbag2 directory "
                                 "(with metadata.yaml) or a folder of them")
        return [LogSource(path)]
    if is_bag(path):
        return [LogSource(path)]
    if is_dataset(path):
        return [LogSource(path, episode, demo) for episode, demo in dataset_sources(path)]
    found = logs_in(path)
    if not found:
        raise InputFileError(path, "no logs here (no .mcap files, no rosbag2 directories "
                             "with a metadata.yaml, not a LeRobot dataset with meta/info.json)")
    return found


def collect(paths: Iterable[Path]) -> list[LogSource]:
    """Every log of `paths` (each expanded), once each, in id order; InputFileError naming
    both logs if two have the same demonstration id."""
    by_id: dict[str, LogSource] = {}
    for path in paths:
        for src in expand(Path(path)):
            other = by_id.get(src.demo_id)
            if other is not None and (other.path.resolve(), other.episode) != (
                    src.path.resolve(), src.episode):
                where = (f"{other.path}" if other.episode is None
                         else f"episode {other.episode} of {other.path}")
                raise InputFileError(src.path, f"demonstration id {src.demo_id!r} is also the "
                                     f"id of {where}; rename one of the two logs")
            by_id[src.demo_id] = src
    return [by_id[k] for k in sorted(by_id)]


def logs_by_id(folder: Path) -> dict[str, Path]:
    """demo_id -> path of the logs directly inside `folder` ({} if it is not a folder)."""
    return {src.demo_id: src.path for src in logs_in(folder)} if folder.is_dir() else {}


def run_logs(run_dir: Path, extra: Sequence[str | os.PathLike[str]] = ()) -> list[LogSource]:
    """RUN/logs/ (its .mcap files and bag directories) plus the `extra` paths (files, bags or
    folders of them), one per demonstration id; a RunDirError if there are none."""
    logs_dir = Path(run_dir) / LOGS_DIR
    if not extra and not logs_dir.is_dir():
        raise RunDirError(run_dir, f"no {LOGS_DIR}/ directory", "run `sas-pipe record` first "
                          "or name logs with --logs")
    paths = [logs_dir] if logs_dir.is_dir() and logs_in(logs_dir) else []
    if not paths and not extra:
        raise RunDirError(logs_dir, "no logs (.mcap files or rosbag2 directories)",
                          "run `sas-pipe record` first")
    return collect([*paths, *(Path(p) for p in extra)])

"""Atomic file output and run-directory checks shared by every stage.

Every stage writes through `atomic_output`: the data goes to a hidden temp file beside the
target and is renamed over it only when complete, so an interrupted batch never leaves a
partial file under a final name, and "the final file exists" means "this item is done".
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from sas_pipe.constants import MANIFEST_FILE
from sas_pipe.errors import RunDirError

TMP_PREFIX = ".tmp-"


def _file_mode() -> int:
    """The mode a plain open() would give a new file: 0666 less the umask (mkstemp uses 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_output(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temp path beside `target`; on success rename it to `target`, else delete it."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f"{TMP_PREFIX}{target.name}.", dir=target.parent)
    os.fchmod(fd, _file_mode())  # outputs are shared files, not secrets
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def write_bytes_atomic(target: str | os.PathLike[str], data: bytes) -> None:
    with atomic_output(target) as tmp:
        tmp.write_bytes(data)


def write_json_atomic(target: str | os.PathLike[str], obj: Any) -> None:
    write_bytes_atomic(target, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


def remove_stale_temps(directory: str | os.PathLike[str]) -> int:
    """Delete temp files a killed process left behind; returns how many."""
    directory = Path(directory)
    n = 0
    if directory.is_dir():
        for p in directory.glob(f"{TMP_PREFIX}*"):
            p.unlink(missing_ok=True)
            n += 1
    return n


def ensure_writable_dir(path: str | os.PathLike[str]) -> Path:
    """Create `path` if needed and check that files can be created in it."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=TMP_PREFIX, dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise RunDirError(path, f"cannot write here ({exc.strerror or exc})",
                          "choose a directory you can write to") from None
    return path


def update_manifest(run_dir: str | os.PathLike[str], stage: str, info: dict[str, Any]) -> None:
    """Record a stage's versions, config and seeds under its own key in RUN/manifest.json."""
    from sas_pipe import __version__

    path = Path(run_dir) / MANIFEST_FILE
    manifest: dict[str, Any] = {}
    if path.exists():
        try:
            manifest = json.loads(path.read_text())
        except (OSError, ValueError):
            manifest = {}
    manifest["sas_pipe_version"] = __version__
    manifest.setdefault("stages", {})[stage] = info
    write_json_atomic(path, manifest)

"""Atomic file output and run-directory checks shared by every stage.

Every stage writes through `atomic_output`: the data goes to a hidden temp file beside the
target and is renamed over it only when complete, so an interrupted batch never leaves a
partial file under a final name, and "the final file exists" means "this item is done".
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from sas_pipe import __version__
from sas_pipe.constants import MANIFEST_FILE
from sas_pipe.errors import OutputWriteError, RunDirError

TMP_PREFIX = ".tmp-"

# Libraries that write through their own I/O (polars' Parquet writer) wrap the OS error in
# their own exception and keep only this text of it.
_WRAPPED_OS_ERROR = re.compile(r"\(os error (\d+)\)")


def write_failure(exc: BaseException) -> str | None:
    """The OS-level reason `exc` is a failed write ("No space left on device"), else None."""
    if isinstance(exc, OSError):
        return exc.strerror or str(exc)
    found = _WRAPPED_OS_ERROR.search(str(exc))
    if found:
        return os.strerror(int(found.group(1)))
    return None


def _writable_parent(target: Path) -> None:
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise OutputWriteError(target, f"{_blocking_file(target.parent)} is a file, "
                                       "where a directory must be") from None
    except OSError as exc:
        raise OutputWriteError(target, exc.strerror or str(exc)) from None


def _blocking_file(path: Path) -> Path:
    """The first ancestor of `path` (or itself) that exists and is not a directory."""
    for p in [*reversed(path.parents), path]:
        if p.exists() and not p.is_dir():
            return p
    return path


def _umask() -> int:
    umask = os.umask(0)   # the only way to read it: set, then restore at once
    os.umask(umask)
    return umask


def _file_mode() -> int:
    """The mode a plain open() would give a new file: 0666 less the umask (mkstemp uses 0600)."""
    return 0o666 & ~_umask()


def _dir_mode() -> int:
    """The mode a plain mkdir() would give a new directory: 0777 less the umask (mkdtemp uses
    0700, which left selection/ and report/ unreadable to the other users of a shared run)."""
    return 0o777 & ~_umask()


@contextlib.contextmanager
def atomic_output(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temp path beside `target`; on success rename it to `target`, else delete it.

    A failed write (full disk, no permission, a directory standing at `target`) raises
    OutputWriteError naming `target`; the previous `target`, if any, is untouched.
    """
    target = Path(target)
    _writable_parent(target)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f"{TMP_PREFIX}{target.name}.", dir=target.parent)
    except OSError as exc:
        raise OutputWriteError(target, exc.strerror or str(exc)) from None
    os.fchmod(fd, _file_mode())  # outputs are shared files, not secrets
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if target.is_dir() and not target.is_symlink():
            raise OutputWriteError(target, "a directory stands at that name; move it away")
        os.replace(tmp_path, target)
    except BaseException as exc:
        tmp_path.unlink(missing_ok=True)
        reason = None if isinstance(exc, OutputWriteError) else write_failure(exc)
        if reason is not None:
            raise OutputWriteError(target, reason) from None
        raise


@contextlib.contextmanager
def atomic_directory(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield an empty temp directory beside `target`; on success it replaces `target` whole.

    For outputs that belong together (selection/: the fits, the errors and the trends of one
    select run): a reader sees the old set or the new one, never a mix. The old directory is
    renamed aside before the new one is renamed in, then removed; a crash between the two
    renames leaves the old set under a temp name, which `remove_stale_temps` clears and which
    the stage rebuilds because `target` is missing.
    """
    target = Path(target)
    check_directory_target(target)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f"{TMP_PREFIX}{target.name}.", dir=target.parent))
    except OSError as exc:
        raise OutputWriteError(target, exc.strerror or str(exc)) from None
    try:
        os.chmod(tmp, _dir_mode())  # the directory is renamed to a shared output, not a secret
        yield tmp
        old = None
        if target.exists() or target.is_symlink():
            old = tmp.with_name(f"{tmp.name}.old")
            os.replace(target, old)
        os.replace(tmp, target)
        if old is not None:
            _remove(old)
    except BaseException as exc:
        _remove(tmp)
        reason = None if isinstance(exc, OutputWriteError) else write_failure(exc)
        if reason is not None:
            raise OutputWriteError(target, reason) from None
        raise


def check_directory_target(target: str | os.PathLike[str]) -> Path:
    """Check (before any work) that an output directory can be written at `target`: its parent
    is writable and no file stands at its name (which would be deleted, not replaced)."""
    target = Path(target)
    _writable_parent(target)
    if (target.exists() or target.is_symlink()) and not target.is_dir():
        raise OutputWriteError(target, "a file stands where a directory must be; move it away")
    try:
        with tempfile.TemporaryFile(prefix=TMP_PREFIX, dir=target.parent):
            pass
    except OSError as exc:
        raise OutputWriteError(target, exc.strerror or str(exc)) from None
    return target


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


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
            _remove(p)
            n += 1
    return n


def ensure_writable_dir(path: str | os.PathLike[str]) -> Path:
    """Create `path` if needed and check that files can be created in it."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        # An unnamed file (O_TMPFILE where the OS has it): a Ctrl-C between creating and
        # removing a named probe left a temp file behind (seen in test_ctrl_c_says_how_to_resume).
        with tempfile.TemporaryFile(prefix=TMP_PREFIX, dir=path):
            pass
    except (FileExistsError, NotADirectoryError):
        raise RunDirError(_blocking_file(path), "is a file, where a directory must be",
                          "move it away or choose another run directory") from None
    except OSError as exc:
        raise RunDirError(path, f"cannot write here ({exc.strerror or exc})",
                          "choose a directory you can write to") from None
    return path


class ManifestError(RunDirError):
    """RUN/manifest.json does not read: every stage refuses it (none replaces it and drops
    the entries it cannot read)."""

    def __init__(self, path: Path, why: str):
        aside = path.with_name(f"{path.name}.damaged")
        super().__init__(path, f"is damaged ({why})",
                         f"move it aside (mv {path} {aside}) and run the stages again: each "
                         "writes its own entry back")


def read_manifest(run_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """RUN/manifest.json ({} when there is none): the one reader every stage, `info` and the
    Python API use. A manifest that does not read is a ManifestError saying how to recover."""
    path = Path(run_dir) / MANIFEST_FILE
    if not path.exists() and not path.is_symlink():
        return {}
    try:
        manifest = json.loads(path.read_text())
    except OSError as exc:
        raise ManifestError(path, exc.strerror or str(exc)) from None
    except ValueError as exc:
        raise ManifestError(path, f"not JSON: {str(exc).splitlines()[0]}") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("stages", {}), dict):
        raise ManifestError(path, "not a JSON object with a \"stages\" object")
    return manifest


def stage_entry(run_dir: str | os.PathLike[str], stage: str) -> dict[str, Any]:
    """One stage's entry of the manifest ({} when it has none)."""
    entry = read_manifest(run_dir).get("stages", {}).get(stage, {})
    return entry if isinstance(entry, dict) else {}


def update_manifest(run_dir: str | os.PathLike[str], stage: str, info: dict[str, Any]) -> None:
    """Record a stage's versions, config and seeds under its own key in RUN/manifest.json. A
    record that changes nothing is not written: a rerun that found everything up to date
    leaves the file as it was, its mtime too (what a build tool or a sync sees)."""
    path = Path(run_dir) / MANIFEST_FILE
    manifest = read_manifest(run_dir)
    # compared as the file reads back (tuples as lists, keys as strings)
    new = json.loads(json.dumps({**manifest, "sas_pipe_version": __version__,
                                 "stages": {**manifest.get("stages", {}), stage: info}}))
    if path.is_file() and new == manifest:
        return
    write_json_atomic(path, new)

"""One writer per run directory: a lock that names its holder.

Two stages writing one run at once interleave their manifest updates and delete each other's
temp files (measured: a select at rho 0.9 left the manifest saying 0.95). Each stage therefore
holds `RUN/.lock` while it writes. The lock is an advisory `flock` on that file, so the kernel
releases it when its holder dies however it dies (kill -9 included): a stale lock cannot
exist, and there is no takeover race. The file's text names the holder (pid, host, stage) so
the loser's one-line error says whom it waits for.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import json
import os
import socket
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from sas_pipe.errors import RunDirError, SasPipeError
from sas_pipe.fsutil import read_manifest

LOCK_FILE = ".lock"

# Locks this process holds, so a stage called from `sas-pipe run` (which holds the lock for
# the whole job) does not lock itself out: flock conflicts between two descriptors of one file
# even within a single process.
_held: dict[Path, int] = {}


class RunLockedError(SasPipeError):
    """Another process holds the run directory's lock."""

    exit_code = 3

    def __init__(self, run_dir: Path, holder: dict):
        self.run_dir, self.holder = run_dir, holder
        who = (f"{holder.get('stage', 'another sas-pipe process')} (pid {holder['pid']} on "
               f"{holder.get('host', '?')})" if "pid" in holder else "another sas-pipe process")
        super().__init__(f"{run_dir}: in use by {who}; wait for it to finish, then run again")


def _holder(fd: int) -> dict:
    try:
        text = os.pread(fd, 4096, 0).decode()
        holder = json.loads(text) if text else {}
    except (OSError, ValueError):
        return {}
    return holder if isinstance(holder, dict) else {}


@contextlib.contextmanager
def run_lock(run_dir: str | os.PathLike[str], stage: str,
             create: bool = True) -> Iterator[Path | None]:
    """Hold RUN/.lock for the block; raise RunLockedError at once if another process holds it.

    create=False: a missing run directory is not created, and the block runs unlocked (the
    stage then reports the missing directory in its own words; there is nothing to protect).
    """
    run_dir = Path(run_dir)
    path = (run_dir / LOCK_FILE).absolute()
    if path in _held:
        yield path
        return
    if run_dir.exists() and not run_dir.is_dir():
        raise RunDirError(run_dir, "is a file, not a run directory", "give a directory path")
    if not create and not run_dir.is_dir():
        yield None
        return
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise RunDirError(run_dir, f"cannot write here ({exc.strerror or exc})",
                          "choose a directory you can write to") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunLockedError(run_dir, _holder(fd)) from None
        me = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "stage": stage})
        os.ftruncate(fd, 0)
        os.pwrite(fd, me.encode(), 0)
        _held[path] = fd
        try:
            # Before any work: a damaged manifest is refused in one line, not replaced by
            # the stage's own entry alone when it ends (issue 30, row 3).
            read_manifest(run_dir)
            yield path
        finally:
            del _held[path]
            # Emptied, not removed: unlinking a flock'd file lets a waiter lock a dead inode
            # while a third process creates and locks a new one.
            os.ftruncate(fd, 0)
    finally:
        os.close(fd)


F = TypeVar("F", bound=Callable[..., Any])


def locks_run(stage: str) -> Callable[[F], F]:
    """Decorate a stage function `fn(run_dir, ...)` to hold the run's lock while it runs."""

    def decorate(fn: F) -> F:
        @functools.wraps(fn)
        def locked(run_dir: Any, *args: Any, **kwargs: Any) -> Any:
            with run_lock(run_dir, stage, create=False):
                return fn(run_dir, *args, **kwargs)

        return locked  # type: ignore[return-value]

    return decorate

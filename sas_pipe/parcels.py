"""Large task payloads through files in shared memory instead of the process pool's pipe.

A local pool sends each item to its worker, and each result back, pickled through a pipe, 64
kB at a time: the writer waits while the reader drains it. select's map tasks return 6 MB of
statistics each, and their workers sat 15-17 ms of every 100 ms task waiting for the stage's
process to read them (47 ms at load 2); its solve tasks receive a megabyte each. A parcel writes
the payload's array buffers (pickle protocol 5, out of band) to one file in a directory in
/dev/shm (memory, not disk) and sends only the pickle's remainder and the buffers' sizes; the
receiver reads the file into buffers of its own and removes it. The arrays arrive with the
same bytes, in buffers numpy allocated, as an unpickled array's are.

Where there is no /dev/shm, or a write to it fails (a full tmpfs), the payload goes through
the pipe as before. The directory is the pool's own (`ParcelDir`): files a dead worker left
are removed with it, and so is the directory of a stage that was killed, by the next one.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

SHARED_MEMORY = Path("/dev/shm")
# Payloads whose array buffers total less than this go through the pipe (the file's system
# calls would cost more than they save).
PARCEL_BYTES = 256 * 1024
_PREFIX = "sas-pipe-parcels-"


@dataclass(frozen=True)
class Parcel:
    """A payload sent by file: the pickle without its buffers, the file, the buffers' sizes."""

    path: str
    head: bytes
    sizes: tuple[int, ...]


def wrap(obj: Any, folder: str | None) -> Any:
    """`obj` as a Parcel in `folder` when its array buffers are large, else `obj` itself."""
    if folder is None:
        return obj
    buffers: list[pickle.PickleBuffer] = []
    head = pickle.dumps(obj, protocol=5, buffer_callback=buffers.append)
    raws = [b.raw() for b in buffers]
    if sum(r.nbytes for r in raws) < PARCEL_BYTES:
        return obj
    path = None
    try:
        fd, path = tempfile.mkstemp(dir=folder)
        with os.fdopen(fd, "wb") as f:
            for r in raws:
                f.write(r)
    except OSError:            # no room in the tmpfs, the directory gone: the pipe, as before
        if path is not None:
            with contextlib.suppress(OSError):
                os.unlink(path)
        return obj
    return Parcel(path, head, tuple(r.nbytes for r in raws))


def unwrap(obj: Any) -> Any:
    """The payload of a Parcel (its file read and removed); anything else as it is."""
    if not isinstance(obj, Parcel):
        return obj
    # numpy's allocator, as for an array unpickled from the pipe (LAPACK can round by the
    # alignment of its arguments: the same allocator keeps the same bits)
    bufs = [np.empty(n, dtype=np.uint8) for n in obj.sizes]
    try:
        with open(obj.path, "rb", buffering=0) as f:
            for b in bufs:
                view, got = memoryview(b), 0
                while got < len(view):
                    n = f.readinto(view[got:])
                    if not n:
                        raise EOFError(f"{obj.path}: a parcel ended early")
                    got += n
    finally:
        with contextlib.suppress(OSError):
            os.unlink(obj.path)
    return pickle.loads(obj.head, buffers=bufs)


def _pid_of(name: str) -> int | None:
    head = name[len(_PREFIX):].split("-", 1)[0]
    return int(head) if head.isdigit() else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class ParcelDir:
    """A pool's directory of parcels in /dev/shm (None where there is none), removed on close
    with whatever a worker that died left in it. Made lazily, on first use."""

    def __init__(self, root: Path = SHARED_MEMORY):
        self.root = root
        self.path: str | None = None
        self._made = False

    def get(self) -> str | None:
        if not self._made:
            self._made = True
            if self.root.is_dir() and os.access(self.root, os.W_OK):
                _remove_orphans(self.root)
                with contextlib.suppress(OSError):
                    self.path = tempfile.mkdtemp(prefix=f"{_PREFIX}{os.getpid()}-",
                                                 dir=self.root)
        return self.path

    def close(self) -> None:
        if self.path is not None:
            shutil.rmtree(self.path, ignore_errors=True)
        self.path, self._made = None, False


def _remove_orphans(root: Path) -> None:
    """Parcel directories of stages that no longer run (killed before they could remove
    theirs)."""
    with contextlib.suppress(OSError):
        for entry in os.scandir(root):
            if entry.name.startswith(_PREFIX) and entry.is_dir(follow_symlinks=False):
                pid = _pid_of(entry.name)
                if pid is not None and not _alive(pid):
                    shutil.rmtree(entry.path, ignore_errors=True)

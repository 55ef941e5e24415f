"""A PyBullet simulator's full state as bytes, and back: what a log attaches at every skill's
start (`state/<skill>.bullet`) and what the closed loop restores. PyBullet saves and restores
only through files, so each goes through a temporary file, removed whatever happens."""

from __future__ import annotations

import os
import tempfile


def save_bullet(client) -> bytes:
    """`client.saveBullet`'s bytes (the client: a pybullet client, e.g. a BulletClient)."""
    fd, tmp = tempfile.mkstemp(suffix=".bullet")
    os.close(fd)
    try:
        client.saveBullet(tmp)
        with open(tmp, "rb") as f:
            return f.read()
    finally:
        os.unlink(tmp)


def restore_bullet(client, bullet: bytes | str | os.PathLike[str]) -> None:
    """`client.restoreState` from `save_bullet`'s bytes, or from a file holding them."""
    if not isinstance(bullet, bytes):
        client.restoreState(fileName=str(bullet))
        return
    fd, tmp = tempfile.mkstemp(suffix=".bullet")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(bullet)
        client.restoreState(fileName=tmp)
    finally:
        os.unlink(tmp)

"""Is every byte of an MCAP log what its writer wrote? Chunk and attachment CRCs, checked.

mcap's reader validates chunk CRCs only when asked and skips attachment CRCs altogether
(`Attachment.read` discards the field), so 64 flipped bytes in a start state
(`state/approach.bullet`) reached PyBullet, which died with signal 11 (issue 30, row 4).
`damage(path)` says which parts of a bare MCAP file fail their checks; record, featurize and
evaluate ask it before they trust a log (a rosbag2 directory's MCAP storage files alike).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

_PREFIX = 9   # an MCAP record's opcode (1 byte) and length (8)


def _attachment(raw: bytes) -> tuple[str, bool]:
    """(name, CRC holds) of one attachment record, opcode and length prefix included."""
    body = raw[_PREFIX:]
    (n,) = struct.unpack_from("<I", body, 16)            # after log_time, create_time
    name = body[20:20 + n].decode("utf-8", "replace")
    (crc,) = struct.unpack_from("<I", body, len(body) - 4)
    return name, crc == 0 or zlib.crc32(body[:-4]) == crc


def attachment_damage(path: Path) -> list[str]:
    """The names of the attachments of MCAP file `path` whose CRC fails (a CRC of 0 means
    "not computed" in the MCAP spec and passes). A file whose summary does not read lists
    nothing here: it fails its reader's own checks."""
    out = []
    with Path(path).open("rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception:  # noqa: BLE001  (mcap raises many types for a damaged summary)
            return out
        for index in summary.attachment_indexes if summary else ():
            f.seek(index.offset)
            raw = f.read(index.length)
            try:
                name, ok = _attachment(raw)
            except (struct.error, ValueError):
                name, ok = index.name, False
            if not ok:
                out.append(index.name or name)
    return out


def chunk_damage(path: Path) -> int:
    """How many chunks of MCAP file `path` fail their CRC (or do not parse)."""
    n = 0
    with Path(path).open("rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception:  # noqa: BLE001
            return 0
        for ci in summary.chunk_indexes if summary else ():
            f.seek(ci.chunk_start_offset)
            try:
                next(iter(StreamReader(f, skip_magic=True, validate_crcs=True).records))
            except Exception:  # noqa: BLE001  (a CRC or a framing error: either way, damaged)
                n += 1
    return n


def damage(path: Path, chunks: bool = True) -> str:
    """'' if every checked part of MCAP file `path` holds its CRC, else one phrase saying
    what fails ("attachment state/approach.bullet fails its CRC check")."""
    path = Path(path)
    if path.suffix != ".mcap" or not path.is_file():
        return ""
    parts = [f"attachment {name}" for name in attachment_damage(path)]
    bad = chunk_damage(path) if chunks else 0
    if bad:
        parts.append(f"{bad} chunk(s)")
    if not parts:
        return ""
    shown = ", ".join(parts[:3]) + (f" and {len(parts) - 3} more" if len(parts) > 3 else "")
    return f"{shown} {'fails its' if len(parts) == 1 else 'fail their'} CRC check"


def storage_mcaps(path: Path) -> list[Path]:
    """The MCAP files a log is stored in: the file itself, or a bag directory's .mcap files."""
    path = Path(path)
    if path.is_dir():
        return sorted(p for p in path.iterdir() if p.is_file() and p.suffix == ".mcap")
    return [path] if path.suffix == ".mcap" else []


def log_damage(path: Path, chunks: bool = True) -> str:
    """`damage` over every MCAP file of a log (a bare file or a bag directory)."""
    for f in storage_mcaps(path):
        found = damage(f, chunks)
        if found:
            return found if f == Path(path) else f"{f.name}: {found}"
    return ""

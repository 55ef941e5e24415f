"""Content digests: what "an input changed" means for every stage's up-to-date checks.

Names, sizes and modification times are not content: `touch` changes the time and nothing
else, and a byte flipped in place keeps the size. Each stage records the SHA-256 of the inputs
it read (a log, a feature table, an abstraction library) and compares digests, never stat
fields, to decide that an output is stale. Hashing is cheap beside the work it saves: 1.4 ms
for a 2.1 MB recorded log, 1445 MB/s (featurizing the log takes about 0.6 s); 29 ms of the
0.97 s an up-to-date featurize of 20 logs takes (`python studies/digests/run.py RUN`).
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
from collections.abc import Iterable
from pathlib import Path

from sas_pipe.data_files import data_path

_PACKAGE_DIR = Path(__file__).parent


def file_digest(path: str | os.PathLike[str], files: Iterable[Path] | None = None) -> str:
    """SHA-256 (hex) of a file's bytes; of a directory (a rosbag2 bag), of its files' relative
    names and bytes in name order (`files`: only those of its files)."""
    path = Path(path)
    if path.is_dir():
        h = hashlib.sha256()
        members = files if files is not None else (q for q in path.rglob("*") if q.is_file())
        for p in sorted(members):
            h.update(str(p.relative_to(path)).encode() + b"\0")
            with open(p, "rb") as f:
                h.update(hashlib.file_digest(f, "sha256").digest())
        return h.hexdigest()
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


@functools.lru_cache(maxsize=256)
def _cached(path: str, size: int, mtime_ns: int) -> str:
    return file_digest(path)


def cached_file_digest(path: str | os.PathLike[str]) -> str:
    """file_digest, computed once per process for a file whose size and time did not change
    (evaluate keys 850 rollouts on a few dozen logs). Only a cache: a digest is still what is
    compared, and a new process hashes again."""
    p = Path(path).resolve()
    st = p.stat()
    return _cached(str(p), st.st_size, st.st_mtime_ns)


def _module_file(name: str) -> Path | None:
    """The source file of sas_pipe module `name` (dotted), or None if it is not one."""
    parts = name.split(".")
    if parts[0] != "sas_pipe":
        return None
    base = _PACKAGE_DIR.joinpath(*parts[1:])
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if cand.is_file():
            return cand
    return None


# What `_imports` looks for, in the source's text: the modules of `import a.b, c as d`, of
# `from a.b import (x, y)` (each name may be a submodule: a.b.x), and module names in string
# literals (the program registries import their packages by name). Function-local imports
# are lines like any other. Scanning the text instead of parsing it (ast) takes a select's 94
# modules from about 0.5 s of CPU to a few milliseconds; it can only find more than a parse
# does (an import written in a docstring counts), never less: tests/test_code_digest.py
# checks every module of the package against the parse.
_IMPORT = re.compile(r"^[ \t]*import[ \t]+([\w.]+(?:[ \t]+as[ \t]+\w+)?"
                     r"(?:[ \t]*,[ \t]*[\w.]+(?:[ \t]+as[ \t]+\w+)?)*)", re.MULTILINE)
_FROM = re.compile(r"^[ \t]*from[ \t]+(\w[\w.]*)[ \t]+import[ \t]*(\((?:[^)#]|#[^\n]*)*\)|[^\n]*)",
                   re.MULTILINE)
_NAMED = re.compile(r"""["'](sas_pipe\.[\w.]+)["']""")
_ALIAS = re.compile(r"[ \t]+as[ \t]+\w+")


def _imports(path: Path) -> Iterable[str]:
    """The sas_pipe modules `path` imports anywhere: function-local imports included, and
    module names in strings (see _IMPORT)."""
    text = path.read_text()
    for m in _IMPORT.finditer(text):
        yield from (_ALIAS.sub("", name).strip() for name in m.group(1).split(","))
    for m in _FROM.finditer(text):
        module = m.group(1)
        yield module
        names = _ALIAS.sub("", re.sub(r"#[^\n]*", "", m.group(2))).strip("() \t\\\n")
        yield from (f"{module}.{n.strip()}" for n in names.split(",") if n.strip())
    yield from _NAMED.findall(text)


def source_closure(roots: Iterable[Path], exclude: Iterable[Path] = ()) -> list[Path]:
    """`roots` and every sas_pipe source file they import, transitively, less `exclude`."""
    skip = {p.resolve() for p in exclude}
    todo = [p.resolve() for p in roots]
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        if path in seen or path in skip:
            continue
        seen.add(path)
        if path == _PACKAGE_DIR.resolve() / "__init__.py":
            continue  # the version string, and the notebook API imported lazily: a leaf
        for name in _imports(path):
            found = _module_file(name)
            if found is not None:
                todo.append(found.resolve())
    return sorted(seen)


def source_digest(paths: Iterable[Path]) -> str:
    """SHA-256 over source files' package-relative names and bytes, in name order."""
    h = hashlib.sha256()
    for p in sorted(paths):
        h.update(str(p.relative_to(_PACKAGE_DIR)).encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


# The packaged data files a closed-loop result depends on, though they are data, not source:
# the models the robots' simulators load by name and the abstraction libraries (the programs'
# parameters). Every robot's, so this names none.
MODEL_SUFFIXES = (".urdf", ".obj", ".toml")


def model_files() -> tuple[str, ...]:
    """The packaged data files with MODEL_SUFFIXES, by name."""
    folder = data_path("__init__.py").parent
    return tuple(sorted(p.name for p in folder.iterdir() if p.suffix in MODEL_SUFFIXES))


def code_digest_of(roots: Iterable[Path], data_files: Iterable[str] | None = None) -> str:
    """The one code digest of every stage that stores results keyed on code (evaluate's
    rollouts, refine's rounds): `roots`, every sas_pipe module they import transitively
    (`source_closure`), and the packaged `data_files` (default `model_files()`). A change in
    any of them, the simulator's code included, makes a stored result stale."""
    h = hashlib.sha256(source_digest(source_closure(roots)).encode())
    for name in model_files() if data_files is None else data_files:
        h.update(name.encode() + b"\0" + data_path(name).read_bytes())
    return h.hexdigest()

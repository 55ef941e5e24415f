"""The code digest's import scan (`digests._imports`) against Python's own parse: what a stage's
results are keyed on must name every sas_pipe module its code imports."""

from __future__ import annotations

import ast
from pathlib import Path

import sas_pipe
from sas_pipe import digests

PACKAGE = Path(sas_pipe.__file__).parent


def _parsed(path: Path) -> set[str]:
    """The imports ast finds: the scan's independent reference."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                and node.value.startswith("sas_pipe."):
            out.add(node.value)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return out


def _modules(names) -> set[Path]:
    return {f for f in map(digests._module_file, names) if f is not None}


def test_the_scan_finds_every_module_the_parse_finds():
    missed = {str(p.relative_to(PACKAGE)): _modules(_parsed(p)) - _modules(digests._imports(p))
              for p in sorted(PACKAGE.rglob("*.py"))}
    assert not {k: v for k, v in missed.items() if v}


def test_the_scan_reads_every_form_of_import(tmp_path):
    src = tmp_path / "m.py"
    src.write_text(
        '"""doc"""\n'
        "import sas_pipe.engine, sas_pipe.errors as E\n"
        "from sas_pipe.programs.sensors import (  # noqa: F401  (import registers)\n"
        "    arm,\n"
        "    blob as b,  # a comment (with brackets)\n"
        ")\n"
        "from sas_pipe import digests as d, fsutil\n"
        "from . import sibling\n"
        "def f():\n"
        "    from sas_pipe.model import stats\n"
        "    return 'sas_pipe.lazy'\n")
    found = {n for n in digests._imports(src) if n.startswith("sas_pipe")}
    assert found == {"sas_pipe.engine", "sas_pipe.errors", "sas_pipe.programs.sensors",
                     "sas_pipe.programs.sensors.arm", "sas_pipe.programs.sensors.blob",
                     "sas_pipe", "sas_pipe.digests", "sas_pipe.fsutil", "sas_pipe.model",
                     "sas_pipe.model.stats", "sas_pipe.lazy"}
    assert _modules(found) == _modules(_parsed(src))


def test_select_s_closure_is_the_parse_s():
    """The scan changes no digest: the closure of select's stage is the same files."""
    from sas_pipe.select import stage
    roots = [Path(stage.__file__)]
    closure = set(digests.source_closure(roots))
    todo, parsed = list(roots), set()
    while todo:
        p = todo.pop().resolve()
        if p in parsed:
            continue
        parsed.add(p)
        if p != (PACKAGE / "__init__.py").resolve():
            todo.extend(f.resolve() for f in _modules(_parsed(p)))
    assert closure == parsed

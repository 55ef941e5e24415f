"""benchmarks/ and studies/ stand on the public API only (issue 29), checked by reading their
source (neither is imported: a test that loaded a benchmark script would tie the suite to it).

Allowed: `sas_pipe` (Run), a stage package's exports (`sas_pipe.<stage>`, not its modules),
`sas_pipe.artifacts`, the core packages (robot, programs, model, fitting, closedloop), the
shared utilities the stages' calls take or return (constants, engine, logs, digests,
data_files) and the synthetic-data writers of sas_pipe.testing and of a robot's package
(sas_pipe.robot.spangle.testing); never a name or module
starting with `_`, nothing from tests/, benchmarks/ or studies/. benchmarks/ holds at most 12 scripts and no helper
modules.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STAGES = {"record", "featurize", "select", "segment", "report", "evaluate", "refine", "export"}
OPEN = {"artifacts", "robot", "programs", "model", "fitting", "closedloop", "constants",
        "engine", "logs", "digests", "data_files", "testing"}
SCRIPTS = sorted((ROOT / "benchmarks").glob("*.py")) + sorted((ROOT / "studies").glob("*/*.py"))


def refusals(path: Path, root: Path = ROOT) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            modules, names = [node.module], [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            modules, names = [a.name for a in node.names], []
        else:
            continue
        for module in modules:
            parts = module.split(".")
            where = f"{path.relative_to(root)}:{node.lineno}: {module}"
            if parts[0] in ("tests", "benchmarks", "studies"):
                out.append(f"{where}: not the package")
            elif parts[0] != "sas_pipe":
                continue
            elif any(p.startswith("_") for p in parts) or any(n.startswith("_") for n in names):
                out.append(f"{where}: a private name")
            elif len(parts) > 1 and parts[1] in STAGES and len(parts) > 2:
                out.append(f"{where}: a stage's internals (import from sas_pipe.{parts[1]})")
            elif len(parts) > 1 and parts[1] not in STAGES | OPEN:
                out.append(f"{where}: not public")
    return out


def test_benchmarks_are_a_few_scripts_without_helpers():
    scripts = sorted(p.name for p in (ROOT / "benchmarks").glob("*.py"))
    assert 0 < len(scripts) <= 12, scripts
    assert not [s for s in scripts if s.startswith("_")], scripts


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_script_imports_only_the_public_api(path):
    assert refusals(path) == []


def test_the_check_refuses_what_it_should(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("from sas_pipe.evaluate.tasks import run_one\n"
                     "from sas_pipe.artifacts.selection import _need\n"
                     "from tests.conftest import RECORDED_SEEDS\n"
                     "import sas_pipe.cliutil\n"
                     "from sas_pipe.select import select\n"
                     "from sas_pipe.closedloop.rollout import rollout\n")
    got = [r.split(": ", 2)[-1] for r in refusals(probe, tmp_path)]
    assert got == ["a stage's internals (import from sas_pipe.evaluate)", "a private name",
                   "not the package", "not public"]

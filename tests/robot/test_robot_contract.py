"""The import-linter contract that only the registry names a robot's package (pyproject.toml)
covers every sas_pipe package and module but the robots' and the registry, so a new one is
not left out of it unseen; and what report and export ask of a robot, each robot answers."""

from __future__ import annotations

import tomllib
from pathlib import Path

from sas_pipe.robot.registry import ROBOTS

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "sas_pipe"
ROBOT_PACKAGES = {"sas_pipe.robot.spangle", "sas_pipe.robot.panda"}


def _children(directory: Path, prefix: str) -> set[str]:
    return {f"{prefix}.{p.stem}" for p in directory.iterdir()
            if (p.suffix == ".py" and p.stem != "__init__")
            or (p.is_dir() and (p / "__init__.py").exists())}


def test_the_robot_contract_names_every_other_module():
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"][
        "contracts"]
    contract = next(c for c in contracts if c["type"] == "forbidden")
    assert set(contract["forbidden_modules"]) == ROBOT_PACKAGES
    robot_dirs = {p for p in (PACKAGE / "robot").iterdir() if (p / "plugin.py").exists()}
    assert {f"sas_pipe.robot.{p.name}" for p in robot_dirs} == ROBOT_PACKAGES
    expected = (_children(PACKAGE, "sas_pipe") - {"sas_pipe.robot"}) | (
        _children(PACKAGE / "robot", "sas_pipe.robot") - ROBOT_PACKAGES
        - {"sas_pipe.robot.registry"})
    assert set(contract["source_modules"]) == expected
    independent = next(c for c in contracts if c["type"] == "independence"
                       and set(c["modules"]) == ROBOT_PACKAGES)
    assert independent


def test_each_robots_report_and_export_facts_name_its_own_topics_and_frames():
    for name in ROBOTS:
        robot = ROBOTS[name]
        assert robot.task
        cameras = {s for s in robot.streams if s.startswith("camera_")}
        assert cameras == {f"camera_{c}" for c in robot.camera_topics}
        for stream, topic in robot.streams.items():
            assert topic in robot.topic_types, (name, stream, topic)
        assert set(robot.camera_frames) <= set(robot.camera_topics)
        assert set(robot.frame_blobs.values()) <= set(robot.blob_colours())
        assert robot.camera_size_px is not None
        for attachment, _link, _com in robot.frame_models.values():
            assert attachment.startswith("model/")

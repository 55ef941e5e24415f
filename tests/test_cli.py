"""The command line: `sas-pipe --help` lists every stage without importing any."""

from __future__ import annotations

import subprocess
import sys

from click.testing import CliRunner

from sas_pipe.cli import _COMMANDS, main


def test_help_lists_each_command_with_its_own_short_help():
    out = CliRunner().invoke(main, ["--help"], terminal_width=200).output
    for name, _module in _COMMANDS:
        own = main.get_command(None, name).get_short_help_str(limit=200 - 6 - 9)
        assert f"{name}" in out and own in out, (name, own)


def test_help_imports_no_stage():
    code = ("import sys; from sas_pipe.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "heavy = [m for m in ('pybullet', 'cv2', 'scipy', 'mcap', 'polars', 'numpy') "
            "if m in sys.modules]\n"
            # a stage package's __init__ is lazy (sas_pipe/lazy.py): none of its modules loads
            "heavy += [m for m in sys.modules if m.startswith('sas_pipe.') and m.count('.') > 1]\n"
            "print(','.join(heavy) or 'none', file=sys.stderr)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stderr.strip().splitlines()[-1] == "none"


def test_every_command_is_present():
    for name, _module in _COMMANDS:
        assert main.get_command(None, name) is not None, name


# record's settings are the robot's episode parameters, select's the fit's (the core's configs)
CORE_CONFIGS = {"record": ("sas_pipe.robot.spangle.config",), "select": ("sas_pipe.model.config",)}


def test_every_stage_package_exports_its_function_and_config():
    import importlib

    for package, function, config in (
            ("record", "record", "RecordConfig"), ("featurize", "featurize", "FeaturizeConfig"),
            ("select", "select", "SelectConfig"), ("segment", "segment", "SegmentConfig"),
            ("report", "report", "ReportConfig"), ("evaluate", "evaluate", "EvaluateConfig"),
            ("refine", "refine", "RefineConfig"), ("export", "export", "ExportConfig"),
            ("run", "run", "RunConfig")):
        pkg = importlib.import_module(f"sas_pipe.{package}")
        assert callable(getattr(pkg, function)), package
        assert getattr(pkg, config).__module__ in (f"sas_pipe.{package}.config",
                                                   *CORE_CONFIGS.get(package, ())), package
        assert getattr(pkg, function).__module__ == f"sas_pipe.{package}.stage", package
        assert {function, config} <= set(pkg.__all__) and {function, config} <= set(dir(pkg))

"""-q / -v on every command (sas_pipe.cliutil.output_options): -q prints only errors, -v adds
one line per item; the default prints the summary lines."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from sas_pipe.cli import _COMMANDS, main
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec
from sas_pipe.testing.runs import make_run
from sas_pipe.testing.synthetic import SyntheticSpec, synthetic_demo


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def lines(res) -> list[str]:
    return [ln for ln in res.stdout.splitlines() if ln.strip()]


@pytest.mark.parametrize("name", [name for name, _ in _COMMANDS])
def test_every_command_has_quiet_and_verbose(name):
    opts = {o for p in main.get_command(None, name).params for o in p.opts}
    assert {"-q", "--quiet", "-v", "--verbose"} <= opts, name


def test_quiet_and_verbose_together_is_one_line_exit_2(tmp_path):
    res = invoke("info", tmp_path, "-q", "-v")
    assert res.exit_code == 2
    assert res.stderr.strip() == "error: --quiet and --verbose together: give one of them"


def test_featurize_lines_by_verbosity(tmp_path):
    run = make_run(tmp_path / "run", logs=(LogSpec(n_steps=4, demo_id="a"),
                                           LogSpec(n_steps=6, demo_id="b")))
    normal = invoke("featurize", run)
    assert normal.exit_code == 0, normal.output
    assert len(lines(normal)) == 1 and lines(normal)[0].startswith("featurize: 2 table(s)")
    quiet = invoke("featurize", run, "-q")
    assert quiet.exit_code == 0 and quiet.output == ""
    verbose = invoke("featurize", run, "--verbose")
    assert verbose.exit_code == 0
    assert lines(verbose) == ["  a: up to date, 4 steps", "  b: up to date, 6 steps",
                              lines(normal)[0].replace("2 table(s) written, 0 up to date",
                                                       "0 table(s) written, 2 up to date")]


def test_select_and_info_lines_by_verbosity(tmp_path):
    spec = SyntheticSpec()
    tables = [(f"d{k}", synthetic_demo(spec, f"d{k}", k), spec.ranges()) for k in range(3)]
    run = make_run(tmp_path / "run", tables=tables)
    lib = tmp_path / "lib.toml"
    lib.write_text(spec.library_toml())
    args = ("select", run, "--abstractions", lib, "--basis", "linear", "--no-trends",
            "--bootstrap", 0)
    normal = invoke(*args)
    assert normal.exit_code == 0, normal.output
    # --force: the selection is up to date now, and would say so instead of selecting
    quiet = invoke(*args, "-q", "--force")
    assert quiet.exit_code == 0 and quiet.output == ""
    verbose = invoke(*args, "-v", "--force")
    per_space = [ln for ln in lines(verbose) if ln.startswith("  ")]
    n_rows = len(spec.segments) * spec.library_toml().count("[[abstraction]]")
    assert len(per_space) == n_rows
    assert [ln for ln in lines(verbose) if not ln.startswith("  ")] == lines(normal)
    assert lines(invoke(*args))[-1] == f"up to date: {run / 'selection'}"   # nothing changed
    assert invoke("info", run, "-q").output == ""
    assert lines(invoke("info", run)) == lines(invoke("info", run, "-v"))  # no logs: no items


def test_record_verbose_names_each_demonstration(real_run):
    res = invoke("record", real_run, "--demos", 2, "-v")
    assert res.exit_code == 0, res.output
    assert lines(res) == ["  demo-000000 (seed 0): already recorded",
                          "  demo-000001 (seed 1): already recorded",
                          "record: 0 succeeded, 0 failed, 2 already recorded"]
    assert invoke("record", real_run, "--demos", 2, "-q").output == ""

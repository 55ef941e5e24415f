"""How the `sas-pipe` program ends (sas_pipe.exiting): the exit code and the exit handlers
are kept whether or not the command let it skip the interpreter's teardown."""

import subprocess
import sys

import pytest

SCRIPT = """
import atexit, sys
from sas_pipe import exiting
atexit.register(lambda: print("handler ran", flush=False))
print("before", end=" ")
if {skip}:
    exiting.skip_teardown()
exiting.exit_program({code})
"""


@pytest.mark.parametrize("skip", [False, True])
@pytest.mark.parametrize("code", [0, 4])
def test_exit_program_keeps_code_handlers_and_output(skip, code):
    out = subprocess.run([sys.executable, "-c", SCRIPT.format(skip=skip, code=code)],
                         capture_output=True, text=True, check=False)
    assert out.returncode == code
    assert out.stdout == "before handler ran\n"


def test_the_program_exits_with_the_commands_code():
    """The console script's entry (sas_pipe.cli.entry) keeps click's and the stages' exit
    codes: a usage error 2, a stage's one-line error 1, help 0."""
    def run(*args):
        return subprocess.run([sys.executable, "-m", "sas_pipe.cli", *args],
                              capture_output=True, text=True, check=False)
    assert run("--help").returncode == 0
    bad = run("select", "/nonexistent/run")
    assert bad.returncode == 1 and bad.stderr.count("\n") == 1
    assert run("select", "--no-such-option", "x").returncode == 2

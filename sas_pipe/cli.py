"""The sas-pipe command line. Each stage's command lives beside its stage and only parses options."""

from __future__ import annotations

import ast
import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Any

import click

from sas_pipe import __version__
from sas_pipe.exiting import exit_program

# (command name, module that defines `command`). A stage's module is imported only when its
# command runs: importing them all (PyBullet, OpenCV, SciPy, MCAP) cost 0.6 s before any help
# was printed. `sas-pipe --help` reads each command's docstring from its source instead.
_COMMANDS = (
    ("record", "sas_pipe.record.cli"),
    ("featurize", "sas_pipe.featurize.cli"),
    ("select", "sas_pipe.select.cli"),
    ("segment", "sas_pipe.segment.cli"),
    ("report", "sas_pipe.report.cli"),
    ("evaluate", "sas_pipe.evaluate.cli"),
    ("refine", "sas_pipe.refine.cli"),
    ("export", "sas_pipe.export.cli"),
    ("run", "sas_pipe.run.cli"),
    ("info", "sas_pipe.info.cli"),
)


def short_help(module: str, limit: int = 80) -> str:
    """The first sentence of `command`'s docstring in `module`, read without importing it."""
    spec = importlib.util.find_spec(module)
    tree = ast.parse(Path(spec.origin).read_text()) if spec and spec.origin else None
    for node in tree.body if tree else ():
        if isinstance(node, ast.FunctionDef) and node.name == "command":
            # a stand-in command with the same help: click's public rule for the short help
            return click.Command(name=module, help=ast.get_docstring(node) or "",
                                 ).get_short_help_str(limit)
    return ""


class StageGroup(click.Group):
    """click's group with two changes.

    A usage error is one line (`error: ...`, exit 2) like every other error of sas-pipe,
    instead of click's four lines of usage, hint and message. And each stage's command is
    imported when it is looked up, not when the group is built (see _COMMANDS).
    """

    def list_commands(self, ctx: click.Context) -> list[str]:
        return [name for name, _ in _COMMANDS]

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        for name, module in _COMMANDS:
            if name == cmd_name:
                return importlib.import_module(module).command
        return None

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        with formatter.section("Commands"):
            # click's own width rule for a command list, so the lines do not wrap
            limit = formatter.width - 6 - max(len(name) for name, _ in _COMMANDS)
            formatter.write_dl([(name, short_help(module, limit)) for name, module in _COMMANDS])

    def main(self, *args: Any, **kwargs: Any) -> Any:
        kwargs["standalone_mode"] = False
        try:
            return super().main(*args, **kwargs)
        except click.UsageError as exc:
            where = exc.ctx.command_path if exc.ctx is not None else "sas-pipe"
            click.echo(f"error: {exc.format_message()} (see '{where} --help')", err=True)
            sys.exit(2)
        except click.ClickException as exc:
            click.echo(f"error: {exc.format_message().splitlines()[0]}", err=True)
            sys.exit(exc.exit_code)
        except click.Abort:
            click.echo("error: interrupted; run the same command again to finish what is "
                       "missing", err=True)
            sys.exit(130)


@click.group(cls=StageGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="sas-pipe")
def main() -> None:
    """Sensorimotor abstraction selection over logged robot demonstrations.

    record -> featurize -> select -> report, each a stage over RUN_DIR; run does all four.
    """


def entry() -> None:
    """The `sas-pipe` program (the console script and `python -m sas_pipe.cli`): `main`, then
    the exit, without the interpreter's teardown where the command allowed it
    (`cliutil.skip_teardown`). Click's test runner calls `main` itself, so a test process
    always exits its own way."""
    try:
        main()
        code: int = 0
    except SystemExit as exc:
        if exc.code is None or isinstance(exc.code, int):
            code = exc.code or 0
        else:    # sys.exit("message"): printed, exit 1, as the interpreter does
            print(exc.code, file=sys.stderr)
            code = 1
    exit_program(code)


if __name__ == "__main__":
    entry()

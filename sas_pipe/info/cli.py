"""`sas-pipe info RUN_DIR`."""

from __future__ import annotations

from pathlib import Path

import click

from sas_pipe.cliutil import Output, output_options, reports_errors


@click.command("info")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@output_options
@reports_errors
def command(run_dir: Path, out: Output) -> None:
    """Say what RUN_DIR holds: stages done, demonstrations, configs and chosen spaces."""
    # imported when the command runs, so that `sas-pipe --help` imports no stage
    from sas_pipe.info import demonstration_lines, describe

    for line in describe(run_dir):
        out.summary(line)
    out.items(demonstration_lines(run_dir))

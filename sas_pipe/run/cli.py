"""`sas-pipe run [RUN_DIR] [--demos N]`: the whole pipeline on the built-in default."""

from __future__ import annotations

from pathlib import Path

import click

from sas_pipe.cliutil import (
    Output,
    config_options,
    engine_options,
    output_options,
    reports_errors,
)
from sas_pipe.engine import EngineConfig
from sas_pipe.run.config import RunConfig
from sas_pipe.run.stage import DEFAULT_RUN_DIR, run


@click.command("run")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path),
                default=DEFAULT_RUN_DIR)
@config_options(RunConfig)
@engine_options
@output_options
@reports_errors
def command(run_dir: Path, cfg: RunConfig, engine: EngineConfig, out: Output) -> None:
    """Record, featurize, select and report into RUN_DIR (default runs/default).

    Ends with the chosen state space per skill segment and the path of the Rerun recording.
    Run again after an interruption: only what is missing is done."""
    # echo prints as the stages go; failed items are named at the end (one line each, exit 4)
    run(run_dir, cfg, engine, echo=out.summary,
        echo_items=out.items)

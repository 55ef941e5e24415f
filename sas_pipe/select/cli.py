"""`sas-pipe select RUN_DIR`: parse options, call select(), print the chosen space per segment."""

from __future__ import annotations

from pathlib import Path

import click

from sas_pipe.cliutil import (
    Output,
    batch_result,
    config_options,
    end_batch,
    engine_options,
    output_options,
    reports_errors,
)
from sas_pipe.engine import EngineConfig
from sas_pipe.model.config import SelectConfig


@click.command("select")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@config_options(SelectConfig)
@click.option("--force", is_flag=True,
              help="Select again even when the selection is up to date (same tables, library, "
                   "config and code).")
@engine_options
@output_options
@reports_errors
def command(run_dir: Path, cfg: SelectConfig, force: bool, engine: EngineConfig,
            out: Output) -> None:
    """Choose a state space (abstraction) per skill segment from RUN_DIR's feature tables."""
    # imported when the command runs, so that `sas-pipe --help` imports no stage
    from sas_pipe.select.choices import choice_lines, space_lines
    from sas_pipe.select.stage import select

    res, failed = batch_result(select, run_dir, cfg, engine, force=force)
    out.items(space_lines(res.selection))
    for line in choice_lines(res.selection, cfg.criterion):
        out.summary(line)
    warning = res.left_out_line()
    if warning:
        out.summary(warning, err=True)
    if res.left_out:
        out.summary(f"select: over {res.n_demos} demonstration(s); {len(res.left_out)} feature "
                    "table(s) left out (one line each on stderr)")
    out.summary(f"up to date: {res.out_dir}" if res.up_to_date else f"wrote {res.out_dir}")
    end_batch(failed)   # exit 4 (sas_pipe.batch)

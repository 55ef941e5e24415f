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
from sas_pipe.constants import SELECTION_DIR
from sas_pipe.engine import Engine, EngineConfig
from sas_pipe.exiting import skip_teardown
from sas_pipe.model.config import SelectConfig
from sas_pipe.select.config import TASK_MODULE, WORKER_PRELOAD, worker_memory_mb

# the selection's summary (sas_pipe.artifacts.selection.SUMMARY_FILE; that module imports
# polars, which this one does not need before the workers start)
SUMMARY_FILE = "selection.json"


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
    # A run with no selection yet (or --force) is fitted for sure: the workers start now,
    # their fork server's imports (a second or more) overlapping this process' import of the
    # stage. A selection that may be up to date starts nothing before select() has checked it.
    pool = Engine(engine, worker_memory_mb(cfg), preload=WORKER_PRELOAD)
    if force or not (run_dir / SELECTION_DIR / SUMMARY_FILE).is_file():
        pool.warm(TASK_MODULE)
    # imported when the command runs, so that `sas-pipe --help` imports no stage
    from sas_pipe.select.choices import choice_lines, space_lines
    from sas_pipe.select.stage import select

    with pool:
        res, failed = batch_result(select, run_dir, cfg, pool, force=force)
    out.items(space_lines(res.selection))
    for line in choice_lines(res.selection, cfg.criterion, cfg.best_by):
        out.summary(line)
    warning = res.left_out_line()
    if warning:
        out.summary(warning, err=True)
    if res.left_out:
        out.summary(f"select: over {res.n_demos} demonstration(s); {len(res.left_out)} feature "
                    "table(s) left out (one line each on stderr)")
    out.summary(f"up to date: {res.out_dir}" if res.up_to_date else f"wrote {res.out_dir}")
    # every output is written and closed, the workers are gone: the program may end without
    # the interpreter's teardown (sas_pipe.exiting)
    skip_teardown()
    end_batch(failed)   # exit 4 (sas_pipe.batch)

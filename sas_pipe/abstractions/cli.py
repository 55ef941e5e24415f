"""`sas-pipe featurize RUN_DIR [--logs PATH...]`: parse options, call `featurize`, print one
summary line."""

from __future__ import annotations

from pathlib import Path

import click

from sas_pipe.abstractions.config import load_config
from sas_pipe.abstractions.featurize import featurize
from sas_pipe.cliutil import (
    Output,
    batch_result,
    end_batch,
    engine_options,
    output_options,
    reports_errors,
)
from sas_pipe.engine import EngineConfig


@click.command("featurize")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--abstractions", "library_path", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="Abstraction library TOML (default: the packaged 20). Only "
              "the programs it uses are run.")
@click.option("--all-programs", is_flag=True, default=None,
              help="Run every registered program, whatever the library uses.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="TOML file with a [featurize] table (e.g. [featurize.topics] "
              "camera = \"/spangle/camera/right/image/compressed\").")
@click.option("--logs", "logs", type=click.Path(path_type=Path), multiple=True,
              help="More logs, besides RUN_DIR/logs/: .mcap files, rosbag2 bag directories "
              "(metadata.yaml + mcap or sqlite3 storage; a split bag is one demonstration) or "
              "folders of them. Demonstration ids are the logs' names. Repeat the option or "
              "give several paths.")
@click.argument("more_logs", nargs=-1, type=click.Path(path_type=Path))
@engine_options
@output_options
@reports_errors
def command(run_dir: Path, library_path: Path | None, all_programs: bool | None,
            config_path: Path | None, logs: tuple[Path, ...], more_logs: tuple[Path, ...],
            engine: EngineConfig, out: Output) -> None:
    """Replay RUN_DIR/logs/ (and --logs) through the abstraction programs into
    RUN_DIR/features/<demo_id>.parquet."""
    if more_logs and not logs:
        raise click.UsageError(f"unexpected argument {more_logs[0]}: paths after RUN_DIR go "
                               "with --logs")
    cfg = load_config(config_path, library_path=library_path, all_programs=all_programs)
    summary, failed = batch_result(featurize, run_dir, cfg, engine, logs=[*logs, *more_logs])
    out.items(summary.item_lines())
    out.summary(summary.line())
    end_batch(failed)   # a line per failed log, exit 4 (sas_pipe.batch)

"""`sas-pipe featurize RUN_DIR [--logs PATH...]`: parse options, call `featurize`, print one
summary line."""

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
from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.featurize.stage import featurize


@click.command("featurize")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@config_options(FeaturizeConfig)
@click.option("--logs", "logs", type=click.Path(path_type=Path), multiple=True,
              help="More logs, besides RUN_DIR/logs/: .mcap files, rosbag2 bag directories "
              "(metadata.yaml + mcap or sqlite3 storage; a split bag is one demonstration) or "
              "folders of them. Demonstration ids are the logs' names. Repeat the option or "
              "give several paths.")
@click.argument("more_logs", nargs=-1, type=click.Path(path_type=Path))
@engine_options
@output_options
@reports_errors
def command(run_dir: Path, cfg: FeaturizeConfig, logs: tuple[Path, ...],
            more_logs: tuple[Path, ...], engine: EngineConfig, out: Output) -> None:
    """Replay RUN_DIR/logs/ (and --logs) through the abstraction programs into
    RUN_DIR/features/<demo_id>.parquet."""
    if more_logs and not logs:
        raise click.UsageError(f"unexpected argument {more_logs[0]}: paths after RUN_DIR go "
                               "with --logs")
    summary, failed = batch_result(featurize, run_dir, cfg, engine, logs=[*logs, *more_logs])
    out.items(summary.item_lines())
    out.summary(summary.line())
    for warning in [summary.warning_line(), *summary.left_out_lines()]:
        if warning:
            out.summary(warning, err=True)
    end_batch(failed)   # a line per failed log, exit 4 (sas_pipe.batch)

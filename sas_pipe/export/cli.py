"""`sas-pipe export RUN_DIR --format lerobot OUT`: parse options, call `export`, print one
summary line."""

from __future__ import annotations

from pathlib import Path

import click

from sas_pipe.cliutil import Output, config_options, output_options, reports_errors
from sas_pipe.export.config import ExportConfig


@click.command("export")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.argument("target", metavar="OUT", type=click.Path(path_type=Path))
@config_options(ExportConfig)
@click.option("--logs", "logs", type=click.Path(path_type=Path), multiple=True,
              help="More logs, besides RUN_DIR/logs/: .mcap files, rosbag2 bag directories or "
              "folders of them (as featurize's --logs). Repeatable.")
@output_options
@reports_errors
def command(run_dir: Path, target: Path, cfg: ExportConfig, logs: tuple[Path, ...],
            out: Output) -> None:
    """Write RUN_DIR's demonstrations (RUN_DIR/logs/) as a LeRobot dataset at OUT."""
    # imported when the command runs, so that `sas-pipe --help` imports no stage
    from sas_pipe.export.stage import export

    summary = export(run_dir, target, cfg, logs=logs)
    out.items(summary.item_lines())
    out.summary(summary.line())

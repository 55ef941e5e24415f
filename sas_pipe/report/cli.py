"""`sas-pipe report RUN_DIR [--demo ID] [--spawn]`: parses options, calls `report()`."""

from __future__ import annotations

import os
import sys

import click

from sas_pipe.cliutil import Output, config_options, output_options, reports_errors
from sas_pipe.report.config import ReportConfig


def has_display() -> bool:
    """A viewer window can open: a display on Linux, or macOS / Windows."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


@click.command(name="report")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=str))
@config_options(ReportConfig)
@click.option("--force", is_flag=True,
              help="Make the report again even when it is up to date (same inputs, settings "
                   "and code).")
@output_options
@reports_errors
def command(run_dir: str, cfg: ReportConfig, force: bool, out: Output) -> None:
    """Write RUN_DIR/report/: report.rrd (Rerun, with a blueprint), figures/ and summary.md."""
    # imported when the command runs, so that `sas-pipe --help` imports no stage
    from sas_pipe.report.stage import report

    open_viewer = cfg.spawn and has_display()
    result = report(run_dir, cfg.replace(spawn=open_viewer), force=force, progress=out.progress)
    if result.up_to_date:
        out.summary(f"report: up to date ({result.recording.parent})")
    if cfg.spawn and not open_viewer:
        out.summary("no display: not opening the viewer; open the recording with "
                    f"`rerun {result.recording}`", err=True)
    out.items(f"  {path}" for path in result.figures)
    out.summary(f"summary: {result.summary}")
    out.summary(f"figures: {len(result.figures)} in {result.summary.parent / 'figures'}")
    out.summary(str(result.recording))

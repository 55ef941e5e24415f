"""`sas-pipe report RUN_DIR [--demo ID] [--spawn]`: parses options, calls `report()`."""

from __future__ import annotations

import os
import sys

import click

from sas_pipe.cliutil import reports_errors


def has_display() -> bool:
    """A viewer window can open: a display on Linux, or macOS / Windows."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


@click.command(name="report")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=str))
@click.option("--demo", "demo_id", default=None, metavar="ID",
              help="Demonstration to show on the timeline (default: the first one).")
@click.option("--spawn", is_flag=True,
              help="Open the Rerun viewer on the recording (where there is a display).")
@click.option("--blob-camera", type=click.Choice(["left", "right"]), default=None,
              help="The camera featurize's blob program read (default: as its tables record).")
@click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")
@click.option("--logs", "logs", type=click.Path(path_type=str), multiple=True,
              help="More logs, besides RUN_DIR/logs/, as featurize --logs takes them: .mcap "
              "files, rosbag2 bag directories or folders of them. Repeat the option.")
@click.option("--segments", type=click.Choice(["recorded", "auto"]), default="recorded",
              show_default=True, help="The segments the selection was made on: auto = the "
              "detected skills (select --segments auto); draws them against the recorded ones.")
@reports_errors
def command(run_dir: str, demo_id: str | None, spawn: bool, blob_camera: str | None,
            no_figures: bool, logs: tuple[str, ...], segments: str) -> None:
    """Write RUN_DIR/report/: report.rrd (Rerun, with a blueprint), figures/ and summary.md."""
    # imported when the command runs, so that `sas-pipe --help` imports no stage
    from sas_pipe.report.config import ReportConfig
    from sas_pipe.report.stage import report

    open_viewer = spawn and has_display()
    result = report(run_dir, ReportConfig(demo_id=demo_id, spawn=open_viewer,
                                          blob_camera=blob_camera, figures=not no_figures,
                                          logs=logs, segments=segments))
    if spawn and not open_viewer:
        click.echo("no display: not opening the viewer; open the recording with "
                   f"`rerun {result.recording}`", err=True)
    click.echo(f"summary: {result.summary}")
    click.echo(f"figures: {len(result.figures)} in {result.summary.parent / 'figures'}")
    click.echo(str(result.recording))

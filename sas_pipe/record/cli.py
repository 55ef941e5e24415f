"""`sas-pipe record RUN_DIR`: parse options, call `record`, print the failures and one summary line."""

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
from sas_pipe.constants import DEFAULT_DEMOS
from sas_pipe.engine import EngineConfig
from sas_pipe.record.config import RecordConfig
from sas_pipe.record.stage import record
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS


@click.command("record")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--demos", "-n", type=int, default=DEFAULT_DEMOS, show_default=True,
              help="Number of demonstrations (seeds SEED, SEED+1, ...).")
@click.option("--seed", "-s", type=int, default=0, show_default=True,
              help="Seed of the first demonstration.")
@click.option("--keep-failed", is_flag=True,
              help="Keep the logs of failed demonstrations (metadata success=false).")
@click.option("--robot", default=DEFAULT_ROBOT, show_default=True, metavar="NAME",
              help="The registered robot (and task) to record: " + ", ".join(ROBOTS.names())
              + ".")
@config_options(RecordConfig)
@engine_options
@output_options
@reports_errors
def command(run_dir: Path, demos: int, seed: int, keep_failed: bool, robot: str,
            cfg: RecordConfig, engine: EngineConfig, out: Output) -> None:
    """Simulate the robot's demonstrations and write RUN_DIR/logs/<demo_id>.mcap per seed."""
    summary, failed = batch_result(record, run_dir, cfg, engine, demos=demos, seed=seed,
                                   keep_failed=keep_failed, robot=robot)
    for note in summary.repaired:
        out.summary(f"repaired: {note}", err=True)
    for r in summary.results:
        if r.status == "kept-failed":   # asked for: data, not a failed item
            out.summary(f"kept: {r.demo_id} failed its task ({r.failure}); its log is kept "
                        "with success=false", err=True)
    out.items(summary.item_lines())
    out.summary(summary.line())
    end_batch(failed)   # a line per demonstration left out, exit 4 (sas_pipe.batch)

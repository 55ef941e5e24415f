"""`sas-pipe evaluate RUN_DIR`: parse options, call evaluate(), print the success table."""

from __future__ import annotations

from pathlib import Path

import click

from sas_pipe.cliutil import batch_result, end_batch, engine_options, reports_errors
from sas_pipe.engine import EngineConfig


def _names(value: str | None, option: str = "") -> list[str] | None:
    """A comma-separated list; None when the option was not given. Given but naming nothing
    (`--segments ,`) is an error: it used to mean "all"."""
    if value is None:
        return None
    names = [v.strip() for v in value.split(",") if v.strip()]
    if not names:
        raise click.BadParameter(f"{value!r} names nothing; leave the option out for the default",
                                 param_hint=option)
    return names


@click.command("evaluate")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--demos", default=None,
              help="Comma-separated demonstration ids to start from (in RUN_DIR/evaluate/logs "
                   "or RUN_DIR/logs); default: the held-out ones.")
@click.option("--segments", default=None,
              help="Comma-separated segments (default: all six); or `auto`: the selection "
                   "was made with select --segments auto, and each recorded segment runs the "
                   "spaces of the detected skill covering most of it (`recorded`: the default).")
@click.option("--heldout", "heldout_demos", type=int, default=10, show_default=True,
              help="Held-out demonstrations to start from; missing ones are recorded into "
                   "RUN_DIR/evaluate/logs (0: all there are, none recorded).")
@click.option("--heldout-seed", type=int, default=None,
              help="Seed of the first held-out demonstration (default: one past the run's "
                   "largest seed).")
@click.option("--horizon", "horizon_factor", type=float, default=1.5, show_default=True,
              help="A rollout runs at most this many times the demonstrated segment length.")
@click.option("--save-rollouts", is_flag=True,
              help="Also write every rollout as an MCAP log under RUN_DIR/evaluate/rollouts.")
@click.option("--spaces", default="chosen,runner_up,worst", show_default=True,
              help="Spaces run in each segment, comma-separated: all (every eligible space), "
                   "chosen, runner_up, worst, or abstraction names.")
@click.option("--no-replay", is_flag=True,
              help="Skip the baseline that replays each demonstration's own commands.")
@click.option("--logs", "logs", type=click.Path(path_type=Path), multiple=True,
              help="More logs to start from, besides RUN_DIR/logs/, as featurize --logs "
              "takes them: .mcap files, rosbag2 bag directories or folders of them (sas-pipe "
              "recordings: the start states are in their metadata and attachments).")
@engine_options
@reports_errors
def command(run_dir: Path, demos: str | None, segments: str | None, heldout_demos: int,
            heldout_seed: int | None, horizon_factor: float, save_rollouts: bool,
            spaces: str, no_replay: bool, logs: tuple[Path, ...], engine: EngineConfig) -> None:
    """Run the fitted policies of the chosen, runner-up and worst abstraction (or --spaces) of
    every segment in the simulator from held-out segment start states; print success rates per
    segment and, per criterion, how well its ranking predicts them (Spearman)."""
    # imported when the command runs, so that `sas-pipe --help` imports no stage
    from sas_pipe.evaluate.config import EvaluateConfig
    from sas_pipe.evaluate.stage import evaluate
    from sas_pipe.segment.labels import SEGMENT_SOURCES

    source = "recorded"
    if segments in SEGMENT_SOURCES:   # --segments auto|recorded: which segmentation, all six
        source, segments = segments, None
    cfg = EvaluateConfig(heldout_demos=heldout_demos, heldout_seed=heldout_seed,
                         horizon_factor=horizon_factor, save_rollouts=save_rollouts,
                         replay=not no_replay, spaces=tuple(_names(spaces, "--spaces")),
                         segments=source)
    result, failed = batch_result(evaluate, run_dir, cfg, engine, demos=_names(demos, "--demos"),
                                  segments=_names(segments, "--segments"), logs=logs)
    for line in result.lines():
        click.echo(line)
    end_batch(failed)   # the rollouts that ran are written; a line per failed one, exit 4

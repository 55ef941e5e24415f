"""`sas-pipe evaluate RUN_DIR`: parse options, call evaluate(), print the success table."""

from __future__ import annotations

from pathlib import Path

import click

from sas_pipe.cliutil import (
    Output,
    batch_result,
    config_options,
    end_batch,
    engine_options,
    name_list,
    output_options,
    reports_errors,
)
from sas_pipe.engine import EngineConfig
from sas_pipe.evaluate.config import EvaluateConfig


def rollout_lines(table) -> list[str]:
    """One line per rollout (`-v`): start, segment, role, space, outcome, steps."""
    return [f"  {r['demo_id']} {r['segment']} {r['role']} {r['abstraction']}: "
            f"{'success' if r['success'] else 'failure'} in {r['steps']} of {r['max_steps']} "
            "steps" for r in table.iter_rows(named=True)]


@click.command("evaluate")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--demos", default=None,
              help="Comma-separated demonstration ids to start from (in RUN_DIR/evaluate/logs "
                   "or RUN_DIR/logs); default: the held-out ones.")
@click.option("--segments", default=None,
              help="Comma-separated segments (default: all six); or `auto`: the selection "
                   "was made with select --segments auto, and each recorded segment runs the "
                   "spaces of the detected skill covering most of it (`recorded`: the default); "
                   "or `phases` (on a selection made with select --segments phases): every "
                   "skill of its phase level (short phases joined), each from its first step "
                   "in the log; or comma-separated skills of that level (to chain; without "
                   "--chain with -c segments=phases).")
@click.option("--chain", is_flag=True,
              help="Run the task chained instead: from each held-out demonstration's start of "
                   "the first segment, the chosen space's policy of every segment in order, the "
                   "next taking over when the goal test holds (RUN/evaluate/chain.parquet).")
@config_options(EvaluateConfig)
@click.option("--logs", "logs", type=click.Path(path_type=Path), multiple=True,
              help="More logs to start from, besides RUN_DIR/logs/, as featurize --logs "
              "takes them: .mcap files, rosbag2 bag directories or folders of them (sas-pipe "
              "recordings: the start states are in their metadata and attachments).")
@engine_options
@output_options
@reports_errors
def command(run_dir: Path, demos: str | None, segments: str | None, chain: bool,
            cfg: EvaluateConfig, logs: tuple[Path, ...], engine: EngineConfig, out: Output) -> None:
    """Run the fitted policies of the chosen, runner-up and worst abstraction (or --spaces) of
    every segment in the simulator from held-out segment start states; print success rates per
    segment and, per criterion, how well its ranking predicts them (Spearman)."""
    # imported when the command runs, so that `sas-pipe --help` imports no stage
    from sas_pipe.evaluate.stage import evaluate
    from sas_pipe.model.config import SELECT_SEGMENT_SOURCES

    if segments in SELECT_SEGMENT_SOURCES:   # --segments auto|recorded|phases: which level
        cfg, segments = cfg.replace(segments=segments), None
    if chain:
        from sas_pipe.evaluate.chain import evaluate_chain

        stage, items = evaluate_chain, None
    else:
        stage, items = evaluate, rollout_lines
    result, failed = batch_result(stage, run_dir, cfg, engine, demos=name_list(demos, "--demos"),
                                  segments=name_list(segments, "--segments"), logs=logs)
    if items is not None:
        out.items(items(result.table))
    for line in result.lines():
        out.summary(line)
    end_batch(failed)   # the rollouts that ran are written; a line per failed one, exit 4

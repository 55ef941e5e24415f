"""`sas-pipe segment RUN_DIR`: parse options, call segment(), print one summary line."""

from __future__ import annotations

from pathlib import Path

import click

from sas_pipe.cliutil import (
    Output,
    batch_result,
    end_batch,
    engine_options,
    output_options,
    reports_errors,
)
from sas_pipe.engine import EngineConfig
from sas_pipe.segment.config import MERGE_ON, REWARDS, SegmentConfig
from sas_pipe.segment.consolidate import CONSOLIDATE
from sas_pipe.segment.viterbi import DRIVER_IDLE, DRIVER_UNITS, MOTOR_MODES, MOTOR_VARIANCES


@click.command("segment")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--features", "features_dir", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Feature tables to read (default RUN_DIR/features).")
@click.option("--abstractions", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Abstraction library TOML (default: the packaged 20); one model each.")
@click.option("--motor", type=click.Choice(MOTOR_MODES), default=SegmentConfig.motor,
              show_default=True, help="Motor evidence: none (CST as published), active or "
              "policy (docs/segment.md).")
@click.option("--motor-variance", type=click.Choice(MOTOR_VARIANCES),
              default=SegmentConfig.motor_variance, show_default=True,
              help="The motor columns' noise variance: per segment, integrated out (segment), "
              "or known, --motor-noise-scale, for every column (known) or an idle program's "
              "only (known-idle); docs/segment.md, push->traverse.")
@click.option("--motor-noise-scale", type=float, default=SegmentConfig.motor_noise_scale,
              show_default=True, help="Prior scale (segment) or variance (known) of the motor "
              "columns' noise, in their declared range's units squared.")
@click.option("--reward", type=click.Choice(REWARDS), default="task", show_default=True,
              help="task: -1 a step and a goal reward at the end; column: the table's reward.")
@click.option("--particles", "max_particles", type=int, default=SegmentConfig.max_particles,
              show_default=True, help="Changepoint hypotheses kept per step.")
@click.option("--merge-on", type=click.Choice(MERGE_ON), default=SegmentConfig.merge_on,
              show_default=True, help="Segments of several demonstrations share a skill when "
              "their abstraction (CST) or only their motor program is the same.")
@click.option("--min-segment-steps", type=int, default=SegmentConfig.min_segment_steps,
              show_default=True, help="No segment is shorter (control steps).")
@click.option("--consolidate", type=click.Choice(CONSOLIDATE), default=SegmentConfig.consolidate,
              show_default=True, help="Merge adjacent segments whose split the return's "
              "(or the total) evidence does not support by --consolidate-min-log-bf nats.")
@click.option("--consolidate-min-log-bf", type=float,
              default=SegmentConfig.consolidate_min_log_bf, show_default=True)
@click.option("--same-program-penalty", type=float,
              default=SegmentConfig.same_program_penalty, show_default=True,
              help="Extra prior cost (nats) of a changepoint that keeps the motor program "
              "(the new segment's model drives the same program as the previous one's).")
@click.option("--driver-penalty", type=float, default=SegmentConfig.driver_penalty,
              show_default=True, help="Extra prior cost (nats) of a changepoint whose segments "
              "on either side have the same driving set (read from the commands, not the "
              "model); 0: off.")
@click.option("--driver-unit", type=click.Choice(DRIVER_UNITS),
              default=SegmentConfig.driver_unit, show_default=True,
              help="The driving set is made of motor programs or of single command levels.")
@click.option("--driver-active-frac", type=float, default=SegmentConfig.driver_active_frac,
              show_default=True, help="A level drives in a segment when its RMS over "
              "max(|lo|, |hi|) of its range exceeds this (select's rule).")
@click.option("--driver-idle", type=click.Choice(DRIVER_IDLE),
              default=SegmentConfig.driver_idle, show_default=True,
              help="A segment in which nothing drives: its own (empty) driving set, or "
              "penalised (a changepoint next to it costs --driver-penalty too).")
@engine_options
@output_options
@reports_errors
def command(run_dir: Path, features_dir: Path | None, abstractions: Path | None, motor: str,
            motor_variance: str, motor_noise_scale: float, reward: str, max_particles: int, merge_on: str, min_segment_steps: int,
            consolidate: str, consolidate_min_log_bf: float, same_program_penalty: float,
            driver_penalty: float, driver_unit: str, driver_active_frac: float,
            driver_idle: str, engine: EngineConfig,
            out: Output) -> None:
    """Find the skill segments of RUN_DIR's demonstrations (CST changepoint detection)."""
    # imported when the command runs, so that `sas-pipe --help` imports no stage
    from sas_pipe.segment.stage import segment

    cfg = SegmentConfig(features_dir=features_dir, abstractions=abstractions, motor=motor,
                        motor_variance=motor_variance, motor_noise_scale=motor_noise_scale,
                        reward=reward, max_particles=max_particles, merge_on=merge_on,
                        min_segment_steps=min_segment_steps, consolidate=consolidate,
                        consolidate_min_log_bf=consolidate_min_log_bf,
                        same_program_penalty=same_program_penalty,
                        driver_penalty=driver_penalty, driver_unit=driver_unit,
                        driver_active_frac=driver_active_frac, driver_idle=driver_idle)
    res, failed = batch_result(segment, run_dir, cfg, engine)
    seg = res.segments
    out.items(f"  {demo}: {part.height} segment(s): {' '.join(part['skill'].to_list())}"
              for (demo,), part in seg.sort("demo_id", "segment_index")
              .partition_by("demo_id", as_dict=True, maintain_order=True).items())
    out.summary(f"{res.n_demos} demonstrations, {seg.height} segments, "
               f"{seg['skill'].n_unique()} skills; wrote {res.out_path}")
    end_batch(failed)   # a line per failed table, exit 4 (sas_pipe.batch)

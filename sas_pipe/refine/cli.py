"""`sas-pipe refine RUN_DIR`: parse options, call refine(), print the curves' summary."""

from __future__ import annotations

from pathlib import Path

import click

from sas_pipe.cliutil import (
    Output,
    config_options,
    engine_options,
    name_list,
    output_options,
    reports_errors,
)
from sas_pipe.engine import EngineConfig
from sas_pipe.refine.config import RefineConfig


@click.command("refine")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--segments", default=None, help="Comma-separated segments (default: all six), or on a selection made with select --segments phases its skills (default: all of its phase level).")
@config_options(RefineConfig)
@engine_options
@output_options
@reports_errors
def command(run_dir: Path, segments: str | None, cfg: RefineConfig, engine: EngineConfig,
            out: Output) -> None:
    """Refine each segment's fitted policy (chosen, runner-up, worst, full; and from zero) by
    PoWER in the simulator from held-out starts; write learning curves to RUN_DIR/refine."""
    from sas_pipe.refine.stage import refine

    result = refine(run_dir, cfg, engine, segments=name_list(segments, "--segments"))
    out.items(f"  {r['segment']} {r['space']} {r['start']} episode {r['episode']}: success "
              f"{r['success_rate']:.2f}, return {r['mean_return']:.4g}"
              for r in result.curves.iter_rows(named=True))
    for line in result.lines():
        out.summary(line)

"""`sas-pipe segment RUN_DIR`: parse options, call segment(), print one summary line."""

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
from sas_pipe.segment.config import SegmentConfig


@click.command("segment")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@config_options(SegmentConfig)
@engine_options
@output_options
@reports_errors
def command(run_dir: Path, cfg: SegmentConfig, engine: EngineConfig, out: Output) -> None:
    """Find the skill segments of RUN_DIR's demonstrations (CST changepoint detection)."""
    # imported when the command runs, so that `sas-pipe --help` imports no stage
    from sas_pipe.artifacts.features import left_out_line
    from sas_pipe.segment.stage import segment

    res, failed = batch_result(segment, run_dir, cfg, engine)
    seg = res.segments
    out.items(f"  {demo}: {part.height} segment(s): {' '.join(part['skill'].to_list())}"
              for (demo,), part in seg.sort("demo_id", "segment_index")
              .partition_by("demo_id", as_dict=True, maintain_order=True).items())
    out.summary(f"{res.n_demos} demonstrations, {seg.height} segments, "
               f"{seg['skill'].n_unique()} skills; wrote {res.out_path}")
    warning = left_out_line(res.left_out_abstractions)
    if warning:
        out.summary(warning, err=True)
    end_batch(failed)   # a line per failed table, exit 4 (sas_pipe.batch)

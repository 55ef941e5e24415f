"""`sas-pipe refine RUN_DIR`: parse options, call refine(), print the curves' summary."""

from __future__ import annotations

from pathlib import Path

import click

from sas_pipe.cliutil import Output, engine_options, output_options, reports_errors
from sas_pipe.engine import EngineConfig
from sas_pipe.evaluate.cli import _names


@click.command("refine")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--segments", default=None, help="Comma-separated segments (default: all six).")
@click.option("--spaces", default="chosen,runner_up,worst,full", show_default=True,
              help="Spaces refined in each segment, comma-separated: chosen, runner_up, worst "
                   "(the selection's ranking), full (every sensor feature of the library).")
@click.option("--from", "initial", default="fitted,zero", show_default=True,
              help="Initial policies, comma-separated: fitted (the fit's weights), zero.")
@click.option("--episodes", type=int, default=100, show_default=True,
              help="Explored episodes (rollouts) per curve (segment, space, start).")
@click.option("--samples", "batch_samples", type=int, default=4, show_default=True,
              help="Explored parameter vectors per batch, each run from every start (one "
                   "PoWER update per batch, then an evaluation).")
@click.option("--heldout", "heldout_demos", type=int, default=5, show_default=True,
              help="Held-out demonstrations whose segment starts are explored from and "
                   "evaluated on (evaluate's pool; missing ones are recorded into "
                   "RUN_DIR/evaluate/logs; 0: all there are).")
@click.option("--heldout-seed", type=int, default=None,
              help="Seed of the first held-out demonstration to record.")
@click.option("--explore", type=float, default=0.2, show_default=True,
              help="Exploration: the policy's output noise at a demonstrated state, in units "
                   "of the demonstrated action's RMS.")
@click.option("--n-best", type=int, default=6, show_default=True,
              help="PoWER's importance sampler: the best episodes so far the update averages.")
@click.option("--horizon", "horizon_factor", type=float, default=1.5, show_default=True,
              help="An episode runs at most this many times the demonstrated segment length.")
@click.option("--seed", type=int, default=0, show_default=True,
              help="Seed of the exploration noise and of the training starts' order.")
@engine_options
@output_options
@reports_errors
def command(run_dir: Path, segments: str | None, spaces: str, initial: str, episodes: int,
            batch_samples: int, heldout_demos: int,
            heldout_seed: int | None, explore: float, n_best: int, horizon_factor: float,
            seed: int, engine: EngineConfig, out: Output) -> None:
    """Refine each segment's fitted policy (chosen, runner-up, worst, full; and from zero) by
    PoWER in the simulator from held-out starts; write learning curves to RUN_DIR/refine."""
    from sas_pipe.refine.config import RefineConfig
    from sas_pipe.refine.stage import refine

    cfg = RefineConfig(episodes=episodes, batch_samples=batch_samples,
                       heldout_demos=heldout_demos,
                       heldout_seed=heldout_seed, explore=explore, n_best=n_best,
                       horizon_factor=horizon_factor, seed=seed,
                       spaces=tuple(_names(spaces, "--spaces")),
                       initial=tuple(_names(initial, "--from")))
    result = refine(run_dir, cfg, engine, segments=_names(segments, "--segments"))
    out.items(f"  {r['segment']} {r['space']} {r['start']} episode {r['episode']}: success "
              f"{r['success_rate']:.2f}, return {r['mean_return']:.4g}"
              for r in result.curves.iter_rows(named=True))
    for line in result.lines():
        out.summary(line)

"""`sas-pipe select RUN_DIR`: parse options, call select(), print the chosen space per segment."""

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
from sas_pipe.select.basis import BASES
from sas_pipe.select.config import ACTIONS, CRITERIA, REWARDS, SEGMENT_SOURCES, SelectConfig
from sas_pipe.select.stats import POLICY_WEIGHTINGS


@click.command("select")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--features", "features_dir", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Feature tables to read (default RUN_DIR/features).")
@click.option("--abstractions", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Abstraction library TOML (default: the packaged 20-abstraction library).")
@click.option("--basis", type=click.Choice(BASES), default="rbf", show_default=True,
              help="rbf: ~200 Gaussian RBFs per abstraction tiled per variable; linear: raw "
                   "columns plus a constant.")
@click.option("--rho", type=float, default=0.95, show_default=True,
              help="Weighting factor: sample j of a segment of T weighs rho^(T-1-j).")
@click.option("--ridge", type=float, default=1e-8, show_default=True,
              help="Ridge of the value fit, added to A's diagonal for the solve only, relative "
                   "to mean(diag A).")
@click.option("--policy-ridge", type=float, default=None,
              help="Ridge of the policy fit (relative, like --ridge); default: chosen per "
                   "space and segment from a grid by held-out action error.")
@click.option("--policy-weighting", type=click.Choice(POLICY_WEIGHTINGS),
              default=SelectConfig.policy_weighting, show_default=True,
              help="Weights of the policy fit's samples: rho (the value fit's, the paper's) "
                   "or uniform (every sample of the segment alike). The value fit stays the "
                   "paper's.")
@click.option("--criterion", type=click.Choice(CRITERIA), default="heldout", show_default=True,
              help="heldout: value error on held-out demonstrations (folds by "
                   "demonstration); paper: the paper's in-sample e_value; bic: Bayesian "
                   "information criterion with the fit's effective degrees of freedom.")
@click.option("--bootstrap", "bootstrap_draws", type=click.IntRange(min=0), default=200,
              show_default=True,
              help="Resamples of the demonstration folds behind each space's win rate (0: "
                   "none).")
@click.option("--reward", type=click.Choice(REWARDS), default="segments", show_default=True,
              help="segments: -1 a step, +1000 on the segment's last step; column: the "
                   "table's reward column.")
@click.option("--actions", type=click.Choice(ACTIONS), default="increment", show_default=True,
              help="increment: the paper's motor programs, state = sensors + the command "
                   "levels m, actions = their change a per step; absolute: actions = m, m not "
                   "in the state.")
@click.option("--no-trends", is_flag=True, help="Skip the per-step error trends.")
@click.option("--segments", type=click.Choice(SEGMENT_SOURCES), default="recorded",
              show_default=True, help="recorded: the tables' segment labels; auto: the "
              "segments found by `sas-pipe segment`.")
@engine_options
@output_options
@reports_errors
def command(run_dir: Path, features_dir: Path | None, abstractions: Path | None, basis: str,
            rho: float, ridge: float, policy_ridge: float | None,
            policy_weighting: str, criterion: str,
            bootstrap_draws: int, reward: str, actions: str, no_trends: bool, segments: str,
            engine: EngineConfig, out: Output) -> None:
    """Choose a state space (abstraction) per skill segment from RUN_DIR's feature tables."""
    # imported when the command runs, so that `sas-pipe --help` imports no stage
    from sas_pipe.select.choices import choice_lines, space_lines
    from sas_pipe.select.stage import select

    cfg = SelectConfig(features_dir=features_dir, abstractions=abstractions, basis=basis,
                       rho=rho, ridge=ridge, policy_ridge=policy_ridge, criterion=criterion,
                       bootstrap_draws=bootstrap_draws, reward=reward, actions=actions,
                       trends=not no_trends, segments=segments,
                       policy_weighting=policy_weighting)
    res, failed = batch_result(select, run_dir, cfg, engine)
    out.items(space_lines(res.selection))
    for line in choice_lines(res.selection, criterion):
        out.summary(line)
    if res.left_out:
        out.summary(f"select: over {res.n_demos} demonstration(s); {len(res.left_out)} feature "
                   "table(s) left out (one line each on stderr)")
    out.summary(f"wrote {res.out_dir}")
    end_batch(failed)   # exit 4 (sas_pipe.batch)

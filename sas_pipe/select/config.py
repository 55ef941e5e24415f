"""SelectConfig: every setting of the select stage, checked when built."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

from sas_pipe.errors import ConfigError
from sas_pipe.select.basis import (
    BASES,
    DEFAULT_CUTOFF_WIDTHS,
    DEFAULT_N_RBF,
    DEFAULT_WIDTH_SPACINGS,
)
from sas_pipe.select.stats import POLICY_WEIGHTINGS

CRITERIA = ("paper", "bic", "heldout")
# criterion -> the selection.parquet column holding its score (lower is better); select ranks
# by it (rank_<criterion>), report and evaluate read it
CRITERION_COLUMNS = {"paper": "e_value", "bic": "bic", "heldout": "heldout"}
REWARDS = ("segments", "column")
ACCUMULATIONS = ("banded", "dense")
ACTIONS = ("increment", "absolute")
SEGMENT_SOURCES = ("recorded", "auto")


# relative to A's mean diagonal: 1e3 already drowns the data a thousandfold
MAX_RIDGE = 1e3


def _within(x: object, lo: float, hi: float, open_lo: bool = False) -> bool:
    """x is a real number (not a bool), finite, in [lo, hi] ((lo, hi] with open_lo)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        return False
    return (lo < x if open_lo else lo <= x) and x <= hi


@dataclass(frozen=True)
class SelectConfig:
    """Settings of `select`.

    features_dir: feature tables to read (default RUN/features).
    abstractions: abstraction library TOML (default: the packaged 20-abstraction library).
    basis: "rbf" (Gaussian RBFs tiled per variable over its declared range) or "linear".
    n_rbf: RBF budget per abstraction, shared equally by its variables (plus one constant).
    width_spacings: RBF standard deviation, in centre spacings.
    cutoff_widths: RBFs are truncated to zero beyond this many standard deviations.
    rho: the paper's weighting factor, 0 < rho <= 1 (weight rho^(T-1-j) on sample j).
    ridge: added to A's diagonal only for solving the value fit, relative to mean(diag(A)).
    policy_ridge: the policy fit's ridge (relative, like `ridge`); None: chosen per (segment,
        abstraction) from `policy_ridges` by the held-out action error across demonstrations
        (folds as for the heldout criterion; with one demonstration, `ridge` is used).
    policy_ridges: the grid the policy's ridge is chosen from.
    policy_weighting: how the policy fit weighs a segment's samples: "rho" (as the value fit,
        rho^(T-1-j), the paper's) or "uniform" (every sample 1). The value fit, e_value and
        e_policy stay the paper's (rho-weighted); docs/select.md has the measurement behind
        the default.
    criterion: which criterion selects: "heldout" (value error on held-out demonstrations;
        with one demonstration there is none and the paper's e_value selects, said in the
        output), "paper" (the paper's in-sample e_value) or "bic".
    bootstrap_draws: resamples of the held-out folds behind each space's win rate (0: none).
    bootstrap_seed: seed of those resamples.
    near_tie_win_rate: with a bootstrap, a space that wins at least this fraction of the
        draws is a near-tie of the chosen one (without one, `near_tie_rel` on the margin).
    reward: "segments" (-1 a step, +1000 on the segment's last step) or "column" (the
        table's `reward` column).
    near_tie_rel: a score within this fraction of |best score| is reported as a near-tie.
    motor_active_frac: a motor program is active in a segment when some command level m of
        it, over the segment's samples, has a root mean square (about zero: non-zero or
        varying) above this fraction of the largest magnitude its declared range allows
        (docs/select.md has the measurement that set it).
    actions: "increment" (the paper's: the state is the sensor columns plus the motor
        program's m columns, the actions its a columns, the change of m per step) or
        "absolute" (the actions are the m columns, and m is not in the state).
    heldout_folds: at most this many held-out folds (leave one demonstration out when there
        are no more demonstrations than folds; otherwise demonstration i is in fold i mod K).
    trends: compute trends.parquet (the error after every step).
    trend_memory_mb: memory budget of one trend task (it groups abstractions to fit).
    accumulation: "banded" (scatter of each sample's few non-zero products) or "dense"
        (one dense matrix product) for A; the same numbers either way. The linear basis
        always uses the dense product (it has no band to exploit).
    segments: "recorded" (the tables' segment labels) or "auto" (RUN/segmentation/
        segments.parquet from `sas-pipe segment`, via sas_pipe.segment.labels.apply).
    """

    features_dir: Path | None = None
    abstractions: Path | None = None
    basis: str = "rbf"
    n_rbf: int = DEFAULT_N_RBF
    width_spacings: float = DEFAULT_WIDTH_SPACINGS
    cutoff_widths: float = DEFAULT_CUTOFF_WIDTHS
    rho: float = 0.95
    ridge: float = 1e-8
    policy_ridge: float | None = None
    policy_ridges: tuple[float, ...] = (1e-8, 1e-6, 1e-4, 1e-3, 1e-2, 1e-1)
    policy_weighting: str = "uniform"
    criterion: str = "heldout"
    reward: str = "segments"
    near_tie_rel: float = 1e-3
    motor_active_frac: float = 0.05
    heldout_folds: int = 10
    trends: bool = True
    trend_memory_mb: float = 1024.0
    accumulation: str = "banded"
    actions: str = "increment"
    segments: str = "recorded"
    bootstrap_draws: int = 200
    bootstrap_seed: int = 0
    near_tie_win_rate: float = 0.1

    def __post_init__(self) -> None:
        if self.basis not in BASES:
            raise ConfigError("basis", self.basis, f"one of {', '.join(BASES)}")
        if not (isinstance(self.n_rbf, int) and self.n_rbf >= 2):
            raise ConfigError("n_rbf", self.n_rbf, "a whole number >= 2")
        if not (0.0 < self.rho <= 1.0):
            raise ConfigError("rho", self.rho, "a number in (0, 1]")
        # Ridges are relative to A's mean diagonal: above 1 the penalty outweighs the data, and
        # an infinite one made every score NaN (and overwrote a good selection).
        if not _within(self.ridge, 0.0, MAX_RIDGE):
            raise ConfigError("ridge", self.ridge, f"a number in [0, {MAX_RIDGE:g}]")
        if self.policy_ridge is not None and not _within(self.policy_ridge, 0.0, MAX_RIDGE):
            raise ConfigError("policy_ridge", self.policy_ridge, f"a number in [0, {MAX_RIDGE:g}]")
        grid = self.policy_ridges
        if not (isinstance(grid, (tuple, list)) and grid and all(
                isinstance(r, (int, float)) and _within(r, 0.0, MAX_RIDGE) for r in grid)):
            raise ConfigError("policy_ridges", grid,
                              f"a non-empty list of numbers in [0, {MAX_RIDGE:g}]")
        object.__setattr__(self, "policy_ridges", tuple(float(r) for r in grid))
        if not (isinstance(self.bootstrap_draws, int) and 0 <= self.bootstrap_draws <= 100_000):
            raise ConfigError("bootstrap_draws", self.bootstrap_draws,
                              "a whole number in [0, 100000]")
        if not (0.0 <= self.near_tie_win_rate <= 1.0):
            raise ConfigError("near_tie_win_rate", self.near_tie_win_rate,
                              "a number in [0, 1]")
        if self.policy_weighting not in POLICY_WEIGHTINGS:
            raise ConfigError("policy_weighting", self.policy_weighting,
                              f"one of {', '.join(POLICY_WEIGHTINGS)}")
        if self.criterion not in CRITERIA:
            raise ConfigError("criterion", self.criterion, f"one of {', '.join(CRITERIA)}")
        if self.reward not in REWARDS:
            raise ConfigError("reward", self.reward, f"one of {', '.join(REWARDS)}")
        if not (_within(self.width_spacings, 0.0, 1e3, open_lo=True)
                and _within(self.cutoff_widths, 0.0, 1e3, open_lo=True)):
            raise ConfigError("width_spacings/cutoff_widths",
                              (self.width_spacings, self.cutoff_widths), "positive numbers")
        if not _within(self.near_tie_rel, 0.0, 1.0):
            raise ConfigError("near_tie_rel", self.near_tie_rel, "a number in [0, 1]")
        if not _within(self.motor_active_frac, 0.0, 1.0):
            raise ConfigError("motor_active_frac", self.motor_active_frac, "a number in [0, 1]")
        if not (isinstance(self.heldout_folds, int) and self.heldout_folds >= 2):
            raise ConfigError("heldout_folds", self.heldout_folds, "a whole number >= 2")
        if not _within(self.trend_memory_mb, 0.0, 1e7, open_lo=True):
            raise ConfigError("trend_memory_mb", self.trend_memory_mb, "a positive number")
        if self.actions not in ACTIONS:
            raise ConfigError("actions", self.actions, f"one of {', '.join(ACTIONS)}")
        if self.accumulation not in ACCUMULATIONS:
            raise ConfigError("accumulation", self.accumulation,
                              f"one of {', '.join(ACCUMULATIONS)}")
        if self.segments not in SEGMENT_SOURCES:
            raise ConfigError("segments", self.segments, f"one of {', '.join(SEGMENT_SOURCES)}")

    def to_dict(self) -> dict:
        d = asdict(self)
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in d.items()}

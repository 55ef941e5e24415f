"""SelectConfig: every setting of the select stage, checked when built."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from sas_pipe.errors import ConfigError
from sas_pipe.model.basis import (
    BASES,
    DEFAULT_CUTOFF_WIDTHS,
    DEFAULT_N_RBF,
    DEFAULT_WIDTH_SPACINGS,
)
from sas_pipe.model.criteria import CRITERIA as CRITERION_REGISTRY
from sas_pipe.model.stats import ACCUMULATION_METHODS, BASIS_SUPPORTS, POLICY_WEIGHTINGS
from sas_pipe.settings import StageSettings, setting

# the registered criteria (model/criteria.py CRITERIA: a new one is one entry there)
CRITERIA = tuple(CRITERION_REGISTRY)
# criterion -> the selection.parquet column holding its score (lower is better); select ranks
# by it (rank_<criterion>), report and evaluate read it
CRITERION_COLUMNS = {name: c.column for name, c in CRITERION_REGISTRY.items()}
REWARDS = ("segments", "column")
ACCUMULATIONS = ACCUMULATION_METHODS
ACTIONS = ("increment", "absolute")
SEGMENT_SOURCES = ("recorded", "auto")
# select also fits on the demonstrator's phases (the phase level, model/phases.py; of the
# other stages only evaluate --chain runs it)
SELECT_SEGMENT_SOURCES = (*SEGMENT_SOURCES, "phases")
# the policy's basis: "same" as the value fit's (--basis), or one of BASES of its own
POLICY_BASES = ("same", *BASES)
# the value fit's: the quadratic basis is a policy basis only (never measured as a value basis)
VALUE_BASES = ("rbf", "linear")
# the equivalent set's tests (select/decide.py)
EQUIVALENCE_TESTS = ("signed_rank", "sign", "bootstrap")
# Which members of the equivalent set `selected` is taken from (select/decide.py).
CHOOSE_FROM = ("set", "core")
BEST_BY = ("sum", "majority", "majority_core")


# relative to A's mean diagonal: 1e3 already drowns the data a thousandfold
MAX_RIDGE = 1e3


def _within(x: object, lo: float, hi: float, open_lo: bool = False) -> bool:
    """x is a real number (not a bool), finite, in [lo, hi] ((lo, hi] with open_lo)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        return False
    return (lo < x if open_lo else lo <= x) and x <= hi


@dataclass(frozen=True)
class SelectConfig(StageSettings):
    """Settings of `select` (each field's help is its metadata: `sas-pipe select --help`)."""

    SECTION = "select"

    features_dir: Path | None = setting(
        None, "Feature tables to read (default RUN_DIR/features).", option="--features",
        aliases=("--features-dir",))
    abstractions: Path | None = setting(
        None, "Abstraction library TOML (default: the run's robot's packaged library, the 20 for the default robot).")
    basis: str = setting(
        "rbf", "rbf: Gaussian RBFs tiled per variable over its declared range; linear: the raw "
        "columns plus a constant.", choices=VALUE_BASES)
    policy_basis: str = setting(
        "linear", "Basis of the policy fit: same (the value fit's, --basis; the paper's) or "
        "rbf/linear/quadratic (the range-scaled columns, their pairwise products and squares, "
        "and a constant), built over the same state columns. The value fit and every "
        "selection criterion stay in --basis. Default linear: its policies succeed "
        "closed loop far more often (docs/select.md).", choices=POLICY_BASES)
    n_rbf: int = setting(
        DEFAULT_N_RBF, "RBF budget per abstraction, shared equally by its variables (plus one "
        "constant).")
    width_spacings: float = setting(
        DEFAULT_WIDTH_SPACINGS, "RBF standard deviation, in centre spacings.")
    cutoff_widths: float = setting(
        DEFAULT_CUTOFF_WIDTHS, "RBFs are truncated to zero beyond this many standard "
        "deviations.")
    rho: float = setting(
        0.95, "The paper's weighting factor, 0 < rho <= 1: sample j of a segment of T weighs "
        "rho^(T-1-j).")
    ridge: float = setting(
        1e-8, "Ridge of the value fit, added to A's diagonal for the solve only, relative to "
        "mean(diag A).")
    policy_ridge: float | None = setting(
        None, "Ridge of the policy fit (relative, like --ridge); default: chosen per segment "
        "and space from --policy-ridges by the held-out action error across demonstrations "
        "(with one demonstration, --ridge).")
    policy_ridges: tuple[float, ...] = setting(
        (1e-8, 1e-6, 1e-4, 1e-3, 1e-2, 1e-1), "The grid the policy's ridge is chosen from.")
    policy_weighting: str = setting(
        "uniform", "Weights of the policy fit's samples: rho (the value fit's, the paper's) or "
        "uniform (every sample 1). The value fit, e_value and e_policy stay the paper's "
        "(docs/select.md has the measurement behind the default).", choices=POLICY_WEIGHTINGS)
    criterion: str = setting(
        "heldout", "heldout: value error on held-out demonstrations (folds by demonstration; "
        "with one demonstration the paper's e_value selects, said in the output); paper: the "
        "paper's in-sample e_value; bic: BIC with the fit's effective degrees of freedom.",
        choices=CRITERIA)
    reward: str = setting(
        "segments", "segments: -1 a step, +1000 on the segment's last step; column: the "
        "table's reward column.", choices=REWARDS)
    near_tie_rel: float = setting(
        1e-3, "Without a bootstrap, a score within this fraction of the reference is a "
        "near-tie.")
    motor_active_frac: float = setting(
        0.05, "A motor program is active in a segment when the RMS of one of its command "
        "levels m exceeds this fraction of the largest magnitude its declared range allows "
        "(docs/select.md).")
    motor_coverage: bool = setting(
        True, "A motor program is also ineligible in a segment where the demonstrations move "
        "a command it leaves to the robot's hold (a velocity it does not drive active, a "
        "set-point it holds changing by more than motor_active_frac of its range: "
        "docs/select.md, Coverage); --no-motor-coverage: activity alone.")
    heldout_folds: int = setting(
        20, "At most this many held-out folds (leave one demonstration out when there are no "
        "more demonstrations; else demonstration i is in fold i mod K). The equivalent set's "
        "fold tests count one vote a fold: up to 20 demonstrations, one a demonstration.")
    trends: bool = setting(True, "Compute trends.parquet (the error after every step).")
    trend_memory_mb: float = setting(
        1024.0, "Memory budget of one trend task (it groups abstractions to fit).")
    accumulation: str = setting(
        "live", "How A is summed for an rbf basis (the same numbers up to rounding; the "
        "linear basis is always dense). live: one matrix product over the functions the "
        "segment's samples activate (the fastest at every shape of the default library); "
        "banded: blocks of 32 samples compacted to the functions they touch; dense: one "
        "product over all functions.", choices=ACCUMULATIONS)
    basis_support: str = setting(
        "data", "Which basis functions a fit is over: data: those some training sample "
        "activates (each fit's own: the summed fit's samples, or per held-out fold the other "
        "folds'), the others dropped and the kept ones stored with the weights; all: every "
        "function of the declared tiling (the paper's fit).", choices=BASIS_SUPPORTS)
    actions: str = setting(
        "increment", "increment: the paper's motor programs, state = sensors + the command "
        "levels m, actions = their change a per step; absolute: actions = m, m not in the "
        "state.", choices=ACTIONS)
    segments: str = setting(
        "recorded", "recorded: the tables' segment labels; auto: RUN_DIR/segmentation/"
        "segments.parquet from `sas-pipe segment`; phases: the tables' phase labels (the "
        "demonstrator's 14 sub-skills, one shorter than 10 steps in most demonstrations "
        "joined to its neighbour in its segment: model/phases.py; a re-entered phase is "
        "several visits).",
        choices=SELECT_SEGMENT_SOURCES)
    bootstrap_draws: int = setting(
        200, "Resamples of the held-out folds behind each space's win rate (0: none).",
        option="--bootstrap", aliases=("--bootstrap-draws",))
    bootstrap_seed: int = setting(0, "Seed of the bootstrap's resamples.")
    equivalence_alpha: float = setting(
        0.05, "A space is in the equivalent set when its criterion is at most the best "
        "space's in at least this share of the bootstrap's resamples (one-sided).")
    equivalence_draws: str = setting(
        "folds", "What the equivalence test resamples for the heldout criterion: folds: the "
        "full fit's held-out error per fold, summed over each draw's folds (paired, no refit); "
        "refit: each draw's refit scored on its out-of-bag folds (the win rates' draws).",
        choices=("folds", "refit"))
    equivalence_test: str = setting(
        "sign", "The equivalent set's test against the best space (one-sided, at "
        "--equivalence-alpha), for the heldout criterion: sign: the exact sign test on the "
        "held-out folds (out when worse on too many of them; one vote a fold, however large "
        "the error); signed_rank: Wilcoxon's exact signed-rank test on the log of each fold's "
        "error ratio; bootstrap: at most the best's score in at least alpha of the "
        "bootstrap's resamples (--equivalence-draws; the paper's criterion and BIC always "
        "take it). Either way a space ranking first in at least alpha of the resamples is in.",
        choices=EQUIVALENCE_TESTS)
    choose_from: str = setting(
        "core", "Which members of the equivalent set the most compact is chosen from: set: all "
        "of them; core: those worse than the best space on at most half of the folds the "
        "fold test compared (the best always; with the bootstrap test, all of them).",
        choices=CHOOSE_FROM)
    best_by: str = setting(
        "majority_core", "Which space is the best one the equivalent set is tested against, for the "
        "heldout criterion with a fold test: sum: the least summed held-out error (rank 1); "
        "majority: the space better than each other on most of the folds, counted over the "
        "pairs of spaces (Copeland; ties by summed error), so that a few catastrophic "
        "demonstrations do not decide it (p_best then the share of the resamples in which a "
        "space is that best); majority_core: the set as sum's, the core the choice is made "
        "from (--choose-from core) around the fold majority's best instead.",
        choices=BEST_BY)
    verdict_min_folds: int = setting(
        5, "With fewer held-out folds (demonstrations) the verdict is `undecided`: too few "
        "resamples to separate spaces.")
    learning_curve: bool = setting(
        True, "Decide again on the first 3, 5, 10, ... folds (selection/curve.parquet): where "
        "the answer stops changing. Its smaller solves cost little.")

    def __post_init__(self) -> None:
        if self.basis not in VALUE_BASES:
            raise ConfigError("basis", self.basis, f"one of {', '.join(VALUE_BASES)}")
        if self.policy_basis not in POLICY_BASES:
            raise ConfigError("policy_basis", self.policy_basis,
                              f"one of {', '.join(POLICY_BASES)}")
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
        if not (isinstance(self.verdict_min_folds, int) and self.verdict_min_folds >= 1):
            raise ConfigError("verdict_min_folds", self.verdict_min_folds, "a whole number >= 1")
        if not (0.0 < self.equivalence_alpha < 1.0):
            raise ConfigError("equivalence_alpha", self.equivalence_alpha,
                              "a number in (0, 1)")
        if self.equivalence_test not in EQUIVALENCE_TESTS:
            raise ConfigError("equivalence_test", self.equivalence_test,
                              f"one of {', '.join(EQUIVALENCE_TESTS)}")
        if self.choose_from not in CHOOSE_FROM:
            raise ConfigError("choose_from", self.choose_from, f"one of {', '.join(CHOOSE_FROM)}")
        if self.best_by not in BEST_BY:
            raise ConfigError("best_by", self.best_by, f"one of {', '.join(BEST_BY)}")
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
        if self.basis_support not in BASIS_SUPPORTS:
            raise ConfigError("basis_support", self.basis_support,
                              f"one of {', '.join(BASIS_SUPPORTS)}")
        if self.segments not in SELECT_SEGMENT_SOURCES:
            raise ConfigError("segments", self.segments,
                              f"one of {', '.join(SELECT_SEGMENT_SOURCES)}")

    @property
    def distinct_policy_basis(self) -> str | None:
        """The policy's basis kind when it differs from the value fit's, else None (`same`, or
        named equal to --basis: one basis, the statistics and outputs exactly as without)."""
        return None if self.policy_basis in ("same", self.basis) else self.policy_basis

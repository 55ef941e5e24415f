"""RefineConfig: every setting of the refine stage, checked when built."""

from __future__ import annotations

import math
from dataclasses import dataclass

from sas_pipe.errors import ConfigError
from sas_pipe.settings import StageSettings, setting

FULL_SPACE = "full"          # every sensor feature of the library plus the motor features
SPACE_KEYWORDS = ("chosen", "runner_up", "worst", FULL_SPACE)
INITIAL = ("fitted", "zero")  # the policy the search starts from: the fit, or zero weights


def _whole(x: object, lo: int) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= lo


@dataclass(frozen=True)
class RefineConfig(StageSettings):
    """Settings of `refine` (each field's help is its metadata; docs/refine.md)."""

    SECTION = "refine"

    episodes: int = setting(
        100, "Explored episodes (rollouts) per curve (segment, space, start). A batch is "
        "--samples explored parameter vectors, each run from every start; raising it later "
        "resumes the stored curves and adds batches.")
    batch_samples: int = setting(
        4, "Explored parameter vectors per batch; the policy is updated after each batch and "
        "then evaluated.", option="--samples", aliases=("--batch-samples",))
    heldout_demos: int = setting(
        5, "Held-out demonstrations whose segment starts the search explores from and every "
        "evaluation runs from without noise: evaluate's pool (RUN_DIR/evaluate/logs, missing "
        "ones recorded), the first ones by name; 0: every one there is.", option="--heldout",
        aliases=("--heldout-demos",))
    unseen: int = setting(
        0, "More held-out starts (the next ones by name after --heldout's) that the learner "
        "never runs: after every batch theta is run from them too, without noise, and the "
        "curves report it (unseen_success_rate): does what is learned carry over? 0: none.")
    repeats: int = setting(
        1, "Runs of every parameter vector (theta and each sample) from every start, the r-th "
        "with its weights times (1 + 1e-12 z_r): a rollout that drives the base is a draw "
        "from a distribution of outcomes (the wheels' contact amplifies a 1e-15 difference to "
        "centimetres), so success from a start is estimated over this many draws. Each run "
        "counts as an episode of the budget.")
    heldout_seed: int | None = setting(
        None, "Seed of the first held-out demonstration to record (default: one past the "
        "run's largest seed).")
    explore: float = setting(
        0.2, "Exploration noise: the standard deviation of the policy's output at a "
        "demonstrated state, in units of the demonstrated action's RMS in the segment (per "
        "motor variable).")
    explore_adapt: float = setting(
        1.0, "The exploration's success rule: after each batch the exploration scale is "
        "multiplied by this ** ((p - 1/5) / (4/5)), p the share of the batch's samples that "
        "beat the policy they explored around; 1: the scale stays --explore (PoWER as "
        "published).")
    n_best: int = setting(
        6, "PoWER's importance sampler: the update averages the n_best samples of highest "
        "weight from every batch so far.")
    horizon_factor: float = setting(
        1.5, "An episode runs at most ceil(this x the demonstrated length) control steps.",
        option="--horizon", aliases=("--horizon-factor",))
    seed: int = setting(0, "Seed of the exploration noise and of the training starts' order.")
    spaces: tuple[str, ...] = setting(
        SPACE_KEYWORDS, "Spaces to refine: chosen, runner_up, worst (by the selection's "
        "ranking) and/or full.")
    initial: tuple[str, ...] = setting(
        INITIAL, "Start from fitted (the fitted policy's weights) and/or zero (all weights "
        "zero): the start column of the outputs.", option="--from", aliases=("--initial",))

    def __post_init__(self) -> None:
        for name, lo in (("episodes", 0), ("batch_samples", 1),
                         ("heldout_demos", 0), ("unseen", 0), ("repeats", 1), ("n_best", 1),
                         ("seed", 0)):
            if not _whole(getattr(self, name), lo):
                raise ConfigError(name, getattr(self, name), f"a whole number >= {lo}")
        if self.unseen and not self.heldout_demos:
            raise ConfigError("unseen", self.unseen, "0 with --heldout 0 (every held-out log "
                              "is a learning start, none is left unseen)")
        s = self.heldout_seed
        if s is not None and not _whole(s, 0):
            raise ConfigError("heldout_seed", s, "a whole number >= 0")
        e = self.explore
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not (
                math.isfinite(e) and 0 < e <= 10):
            raise ConfigError("explore", e, "a number in (0, 10]")
        a = self.explore_adapt
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not (
                math.isfinite(a) and 1 <= a <= 100):
            raise ConfigError("explore_adapt", a, "a number in [1, 100]")
        h = self.horizon_factor
        if isinstance(h, bool) or not isinstance(h, (int, float)) or not 0 < h <= 100:
            raise ConfigError("horizon_factor", h, "a number in (0, 100]")
        for name, allowed in (("spaces", SPACE_KEYWORDS), ("initial", INITIAL)):
            v = getattr(self, name)
            if isinstance(v, str) or not v or any(x not in allowed for x in v):
                raise ConfigError(name, v, f"a non-empty list of {', '.join(allowed)}")
            object.__setattr__(self, name, tuple(dict.fromkeys(v)))

    def batches(self, n_starts: int) -> int:
        """Batches that spend the episode budget with `n_starts` starts."""
        return math.ceil(self.episodes / (self.batch_samples * max(1, n_starts)))

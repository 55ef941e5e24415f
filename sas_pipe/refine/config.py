"""RefineConfig: every setting of the refine stage, checked when built."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from sas_pipe.errors import ConfigError

FULL_SPACE = "full"          # every sensor feature of the library plus the motor features
SPACE_KEYWORDS = ("chosen", "runner_up", "worst", FULL_SPACE)
INITIAL = ("fitted", "zero")  # the policy the search starts from: the fit, or zero weights


def _whole(x: object, lo: int) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= lo


@dataclass(frozen=True)
class RefineConfig:
    """Settings of `refine`.

    episodes: explored episodes (rollouts) per curve (segment, space, start). A batch is
        `batch_samples` explored parameter vectors, each run from every start, so there are
        ceil(episodes / (batch_samples x starts)) batches. Raising it later resumes the stored
        curves and adds batches.
    batch_samples: explored parameter vectors per batch; the policy is updated after each
        batch and then evaluated.
    heldout_demos: held-out demonstrations whose segment starts the search explores from and
        every evaluation runs the policy from without noise (the curve's success_rate and
        mean_return): evaluate's pool (logs the selection did not read, RUN/evaluate/logs,
        missing ones recorded), the first `heldout_demos` by name; 0: every one there is.
    heldout_seed: seed of the first held-out demonstration to record (None: one past the run's
        largest seed), as evaluate's --heldout-seed.
    explore: exploration noise, as the standard deviation of the policy's output at a
        demonstrated state in units of the demonstrated action's RMS in the segment (per motor
        variable); the per-weight standard deviation follows from the basis (docs/refine.md).
    n_best: PoWER's importance sampler: the update averages the n_best samples of highest
        weight from every batch so far.
    horizon_factor: an episode runs at most ceil(horizon_factor x the demonstrated length).
    seed: seed of the exploration noise and of the order of the training starts.
    spaces: "chosen", "runner_up", "worst" (by the selection's ranking) and/or "full".
    initial: "fitted" (the fitted policy's weights) and/or "zero" (all weights zero): the
        `start` column of the outputs.
    """

    episodes: int = 100
    batch_samples: int = 4
    heldout_demos: int = 5
    heldout_seed: int | None = None
    explore: float = 0.2
    n_best: int = 6
    horizon_factor: float = 1.5
    seed: int = 0
    spaces: tuple[str, ...] = SPACE_KEYWORDS
    initial: tuple[str, ...] = INITIAL

    def __post_init__(self) -> None:
        for name, lo in (("episodes", 0), ("batch_samples", 1),
                         ("heldout_demos", 0), ("n_best", 1), ("seed", 0)):
            if not _whole(getattr(self, name), lo):
                raise ConfigError(name, getattr(self, name), f"a whole number >= {lo}")
        s = self.heldout_seed
        if s is not None and not _whole(s, 0):
            raise ConfigError("heldout_seed", s, "a whole number >= 0")
        e = self.explore
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not (
                math.isfinite(e) and 0 < e <= 10):
            raise ConfigError("explore", e, "a number in (0, 10]")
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

    def to_dict(self) -> dict:
        return asdict(self)

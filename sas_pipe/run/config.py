"""RunConfig: the settings of `sas-pipe run`, checked when built."""

from __future__ import annotations

from dataclasses import dataclass

from sas_pipe.constants import DEFAULT_DEMOS
from sas_pipe.errors import ConfigError
from sas_pipe.settings import StageSettings, setting


@dataclass(frozen=True)
class RunConfig(StageSettings):
    """The default pipeline, end to end (each field's help is its metadata)."""

    SECTION = "run"

    demos: int = setting(DEFAULT_DEMOS, "Demonstrations to record (seeds SEED .. SEED+DEMOS-1).")
    seed: int = setting(0, "Seed of the first demonstration.")
    keep_failed: bool = setting(
        False, "Keep the logs of demonstrations that fail their task (success=false) and use "
        "them as data.")

    def __post_init__(self) -> None:
        if isinstance(self.demos, bool) or not isinstance(self.demos, int) or self.demos < 1:
            raise ConfigError("demos", self.demos, "a whole number >= 1")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError("seed", self.seed, "a whole number >= 0")

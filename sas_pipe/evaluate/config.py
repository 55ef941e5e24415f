"""EvaluateConfig: every setting of the evaluate stage, checked when built."""

from __future__ import annotations

from dataclasses import dataclass

from sas_pipe.artifacts.evaluation import ROLES
from sas_pipe.errors import ConfigError
from sas_pipe.model.config import SELECT_SEGMENT_SOURCES
from sas_pipe.settings import StageSettings, setting

SPACE_KEYWORDS = ("all", *ROLES)


@dataclass(frozen=True)
class EvaluateConfig(StageSettings):
    """Settings of `evaluate` (each field's help is its metadata)."""

    SECTION = "evaluate"

    heldout_demos: int = setting(
        10, "Held-out demonstrations to evaluate from (their segment start states are the "
        "rollouts' starts); missing ones are recorded into RUN_DIR/evaluate/logs. 0: every "
        "held-out log already there, none recorded.", option="--heldout",
        aliases=("--heldout-demos",))
    heldout_seed: int | None = setting(
        None, "Seed of the first held-out demonstration: given, the starts are the first N "
        "successful demonstrations from it on (recorded where missing), whatever other "
        "held-out logs RUN/evaluate/logs holds; default: those logs first, then new seeds one "
        "past the largest the run recorded.")
    horizon_factor: float = setting(
        1.5, "A rollout runs at most ceil(this x the demonstrated segment length) control "
        "steps.", option="--horizon", aliases=("--horizon-factor",))
    save_rollouts: bool = setting(
        False, "Also write every rollout as an MCAP log (RUN_DIR/evaluate/rollouts/): the "
        "recorder's channels with the policy's commands.")
    replay: bool = setting(
        True, "Also replay each demonstration's own logged commands open loop from every "
        "segment start (role replay), judged by the same goal test: the baseline showing the "
        "goal is reachable from that start.")
    handoff: bool = setting(
        False, "Also run the handoff test: from each policy rollout's end state, the "
        "demonstrator's controller of the next segment (state feedback, within its budget); "
        "column handoff (the last segment: its goal test), and the no-policy control, the "
        "same controller from the segment's own start (column handoff_control).")
    spaces: tuple[str, ...] = setting(
        ROLES, "Which spaces of each segment run: all (every eligible space), chosen "
        "(select's selected space), runner_up (the best-ranked other eligible space), worst (the "
        "worst-ranked eligible space), or abstraction names (run "
        "in every segment where they are eligible); any mix.")
    # demonstrator by default: on the validation starts (2000-2009) the derived tests chained
    # no approach to its end (0 of 10, the demonstrator's rule 1) and failed 2 of 20 unseen
    # demonstrations' own ends (docs/evaluate.md)
    goal_test: str = setting(
        "demonstrator", "The goal test that ends a skill's rollout and switches the chain: derived "
        "(from where the training demonstrations end each skill: their end states' spread, "
        "RUN_DIR/evaluate/goal_tests.json) or demonstrator (the demonstrator's own stopping "
        "rule).", choices=("derived", "demonstrator"))
    goal_quantile: float = setting(
        0.95, "A derived goal test's tolerance per quantity: this quantile of the training "
        "demonstrations' absolute deviations from their median end value (at least the "
        "robot's floor).")
    termination: str = setting(
        "goal", "What switches the chain (--chain) from a skill to the next: goal (its goal "
        "test holds) or learned (a classifier of the robot's own features, fitted on the "
        "training demonstrations, says the next skill's start is reached; "
        "RUN_DIR/evaluate/switches.json).", choices=("goal", "learned"))
    on_horizon: str = setting(
        "fail", "What a skill's horizon running out does in the chain (--chain): fail (the "
        "episode fails there, the skills after it do not run) or next (the next skill takes "
        "over there, and the task's own goal, the last skill's goal test, judges the "
        "episode).", choices=("fail", "next"))
    switch_features: str = setting(
        "next", "The features the learned switch (--termination learned) classifies: next (the "
        "next skill's chosen space's, CST's initiation set) or both (the current skill's and "
        "the next's chosen spaces' together).", choices=("next", "both"))
    # set by the command from --segments auto|recorded (--segments otherwise names segments)
    segments: str = setting(
        "recorded", "The segments the selection was made on: recorded, auto (select "
        "--segments auto: each recorded segment runs the spaces of the detected skill covering "
        "most of it) or phases (select --segments phases: only --chain, every skill of the "
        "selection's phase level).", cli=False)

    def __post_init__(self) -> None:
        n = self.heldout_demos
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ConfigError("heldout_demos", n, "a whole number >= 0")
        s = self.heldout_seed
        if s is not None and (isinstance(s, bool) or not isinstance(s, int) or s < 0):
            raise ConfigError("heldout_seed", s, "a whole number >= 0")
        h = self.horizon_factor
        # finite and bounded: --horizon inf ran a failing rollout for ever
        if isinstance(h, bool) or not isinstance(h, (int, float)) or not 0 < h <= 100:
            raise ConfigError("horizon_factor", h, "a number in (0, 100]")

        if self.goal_test not in ("derived", "demonstrator"):
            raise ConfigError("goal_test", self.goal_test, "derived or demonstrator")
        if self.termination not in ("goal", "learned"):
            raise ConfigError("termination", self.termination, "goal or learned")
        if self.on_horizon not in ("fail", "next"):
            raise ConfigError("on_horizon", self.on_horizon, "fail or next")
        if self.switch_features not in ("next", "both"):
            raise ConfigError("switch_features", self.switch_features, "next or both")
        q = self.goal_quantile
        if isinstance(q, bool) or not isinstance(q, (int, float)) or not 0 < q <= 1:
            raise ConfigError("goal_quantile", q, "a number in (0, 1]")

        if isinstance(self.spaces, str) or not self.spaces or not all(
                isinstance(x, str) and x for x in self.spaces):
            raise ConfigError("spaces", self.spaces, "a non-empty list of names")
        object.__setattr__(self, "spaces", tuple(self.spaces))
        if self.segments not in SELECT_SEGMENT_SOURCES:
            raise ConfigError("segments", self.segments,
                              f"one of {', '.join(SELECT_SEGMENT_SOURCES)}")

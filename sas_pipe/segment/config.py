"""SegmentConfig: every setting of the segment stage, checked when built (docs/segment.md
gives each default and its reason)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

from sas_pipe.errors import ConfigError
from sas_pipe.model.basis import DEFAULT_CUTOFF_WIDTHS, DEFAULT_WIDTH_SPACINGS
from sas_pipe.segment.consolidate import CONSOLIDATE
from sas_pipe.segment.evidence import RegressionPrior
from sas_pipe.segment.viterbi import (
    DRIVER_IDLE,
    DRIVER_UNITS,
    MOTOR_MODES,
    MOTOR_VARIANCES,
    ChangepointSettings,
)

REWARDS = ("task", "column")
MERGE_ON = ("abstraction", "motor")


@dataclass(frozen=True)
class SegmentConfig:
    """Settings of `segment`.

    features_dir: feature tables to read (default RUN/features).
    abstractions: abstraction library TOML (default: the packaged 20); one model per entry.
    n_rbf: RBF budget per model (select's basis with a smaller budget: docs/segment.md).
    width_spacings, cutoff_widths: as select's basis.
    reward: "task" (-1 a step, goal_reward more on the demonstration's last step) or
        "column" (the table's reward column).
    goal_reward: the task's goal reward (reward="task").
    max_particles: changepoint hypotheses kept per step (the particle filter's bound).
    min_segment_steps: no segment is shorter (control steps).
    expected_segment_steps: mean of the geometric prior on segment length (control steps).
    weight_precision, constant_precision: prior precision of the basis weights, in units of
        the inverse noise variance (the constant's is near zero: a free offset).
    noise_shape, noise_scale: inverse-gamma prior of the return's noise variance (reward^2).
    motor_noise_scale: the same for a motor column scaled by its declared range (shape is
        noise_shape); with motor_variance="known", the noise variance itself.
    motor_variance: "segment" (each segment's motor columns have their own noise variance,
        integrated out under the inverse-gamma prior), "known" (every motor column's noise
        variance is motor_noise_scale, in every segment) or "known-idle" (only an idle
        program's columns have the known variance): extensions, docs/segment.md,
        "push->traverse".
    motor: motor evidence, the extension: "none" (CST as published), "active" (the segment's
        program may drive, others idle) or "policy" (its program's commands regressed on the
        model's basis, others idle).
    merge_min_log_bf: segments of two demonstrations may join one skill only when they share
        the abstraction and the log Bayes factor of one joint fit over two separate ones
        exceeds this (default -inf: no threshold, the Bayes factor only ranks the candidate
        alignments; docs/segment.md, "Merging", says why).
    merge_on: "abstraction" (CST: only segments of the same abstraction share a skill) or
        "motor" (an extension: the same motor program suffices).
    consolidate: after the search, merge adjacent segments of a demonstration that one fit
        explains (an extension, consolidate.py): "none", "return" (a changepoint is kept only
        when the return's evidence supports it, CST's value-function criterion) or "total"
        (return and motor evidence together).
    consolidate_min_log_bf: a changepoint is kept only when its log Bayes factor (the split
        against one segment) is at least this (nats).
    same_program_penalty: an extra log-prior cost (nats, >= 0) of a changepoint whose new
        segment's model has the same motor program as the previous segment's model (an
        extension: changing skill inside one controller should need more evidence than
        switching controllers; docs/segment.md, "Same-program penalty"). 0: CST's prior.
    driver_penalty: an extra log-prior cost (nats, >= 0) of a changepoint whose segments on
        either side have the same driving set: the programs (driver_unit "program") or the
        single command levels ("column") whose levels drive in the segment by select's
        activity rule, read from the commands, not from the model that explains the segment
        (an extension; docs/segment.md, "a penalty on the driving program"). 0: off. Not
        together with same_program_penalty.
    driver_unit: "program" or "column" (above).
    driver_active_frac: a group drives in a segment when the largest root mean square about
        zero of its levels, over max(|lo|, |hi|) of their declared range, exceeds this
        (select's motor_active_frac and its default, docs/select.md "Eligibility").
    driver_idle: "set" (a segment in which nothing drives has the empty driving set, a set
        like any other) or "penalised" (a changepoint next to such a segment costs
        driver_penalty too: nothing drives there, so it is no skill of its own).
    """

    features_dir: Path | None = None
    abstractions: Path | None = None
    n_rbf: int = 40
    width_spacings: float = DEFAULT_WIDTH_SPACINGS
    cutoff_widths: float = DEFAULT_CUTOFF_WIDTHS
    reward: str = "task"
    goal_reward: float = 1000.0
    max_particles: int = 30
    min_segment_steps: int = 10
    expected_segment_steps: float = 200.0
    weight_precision: float = 1e-4
    constant_precision: float = 1e-8
    noise_shape: float = 1.0
    noise_scale: float = 1.0
    motor_noise_scale: float = 1e-4
    motor: str = "policy"
    motor_variance: str = "segment"
    merge_min_log_bf: float = float("-inf")
    merge_on: str = "motor"
    consolidate: str = "none"
    consolidate_min_log_bf: float = 0.0
    same_program_penalty: float = 0.0
    driver_penalty: float = 0.0
    driver_unit: str = "program"
    driver_active_frac: float = 0.05
    driver_idle: str = "set"

    def __post_init__(self) -> None:
        if not (isinstance(self.n_rbf, int) and self.n_rbf >= 2):
            raise ConfigError("n_rbf", self.n_rbf, "a whole number >= 2")
        if self.reward not in REWARDS:
            raise ConfigError("reward", self.reward, f"one of {', '.join(REWARDS)}")
        if not (isinstance(self.max_particles, int) and self.max_particles >= 2):
            raise ConfigError("max_particles", self.max_particles, "a whole number >= 2")
        if not (isinstance(self.min_segment_steps, int) and self.min_segment_steps >= 1):
            raise ConfigError("min_segment_steps", self.min_segment_steps, "a whole number >= 1")
        if not self.expected_segment_steps > 1.0:
            raise ConfigError("expected_segment_steps", self.expected_segment_steps,
                              "a number > 1")
        for name in ("weight_precision", "constant_precision", "noise_shape", "noise_scale",
                     "motor_noise_scale", "width_spacings", "cutoff_widths"):
            if not getattr(self, name) > 0:
                raise ConfigError(name, getattr(self, name), "a positive number")
        if self.merge_on not in MERGE_ON:
            raise ConfigError("merge_on", self.merge_on, f"one of {', '.join(MERGE_ON)}")
        if self.consolidate not in CONSOLIDATE:
            raise ConfigError("consolidate", self.consolidate, f"one of {', '.join(CONSOLIDATE)}")
        if not isinstance(self.consolidate_min_log_bf, (int, float)) or not math.isfinite(
                self.consolidate_min_log_bf):
            raise ConfigError("consolidate_min_log_bf", self.consolidate_min_log_bf,
                              "a finite number (nats)")
        if (isinstance(self.same_program_penalty, bool)
                or not isinstance(self.same_program_penalty, (int, float))
                or not math.isfinite(self.same_program_penalty)
                or self.same_program_penalty < 0):
            raise ConfigError("same_program_penalty", self.same_program_penalty,
                              "a finite number >= 0 (nats)")
        if (isinstance(self.driver_penalty, bool)
                or not isinstance(self.driver_penalty, (int, float))
                or not math.isfinite(self.driver_penalty) or self.driver_penalty < 0):
            raise ConfigError("driver_penalty", self.driver_penalty,
                              "a finite number >= 0 (nats)")
        if self.driver_penalty and self.same_program_penalty:
            raise ConfigError("driver_penalty", self.driver_penalty,
                              "0 when same_program_penalty is set (use one of the two)")
        if self.driver_unit not in DRIVER_UNITS:
            raise ConfigError("driver_unit", self.driver_unit, f"one of {', '.join(DRIVER_UNITS)}")
        if self.driver_idle not in DRIVER_IDLE:
            raise ConfigError("driver_idle", self.driver_idle, f"one of {', '.join(DRIVER_IDLE)}")
        if (isinstance(self.driver_active_frac, bool)
                or not isinstance(self.driver_active_frac, (int, float))
                or not 0 < self.driver_active_frac < 1):
            raise ConfigError("driver_active_frac", self.driver_active_frac,
                              "a number in (0, 1)")
        if self.motor not in MOTOR_MODES:
            raise ConfigError("motor", self.motor, f"one of {', '.join(MOTOR_MODES)}")
        if self.motor_variance not in MOTOR_VARIANCES:
            raise ConfigError("motor_variance", self.motor_variance,
                              f"one of {', '.join(MOTOR_VARIANCES)}")

    @property
    def return_prior(self) -> RegressionPrior:
        return RegressionPrior(self.weight_precision, self.constant_precision,
                               self.noise_shape, self.noise_scale)

    @property
    def motor_prior(self) -> RegressionPrior:
        return RegressionPrior(self.weight_precision, self.constant_precision,
                               self.noise_shape, self.motor_noise_scale)

    @property
    def changepoints(self) -> ChangepointSettings:
        return ChangepointSettings(self.max_particles, self.min_segment_steps,
                                   self.expected_segment_steps, self.return_prior,
                                   self.motor_prior, self.motor, self.motor_variance,
                                   float(self.same_program_penalty),
                                   float(self.driver_penalty), float(self.driver_active_frac),
                                   self.driver_idle)

    def to_dict(self) -> dict:
        d = asdict(self)
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in d.items()}

"""SegmentConfig: every setting of the segment stage, checked when built (docs/segment.md
gives each default and its reason)."""

from __future__ import annotations

import math
from dataclasses import dataclass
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
from sas_pipe.settings import StageSettings, setting

REWARDS = ("task", "column")
MOTOR_BASES = ("rbf", "linear")
MERGE_ON = ("abstraction", "motor", "commands")
MERGE_JOIN_BY = ("length", "fixed")
FIRST_LEVELS = ("next", "recorded")


@dataclass(frozen=True)
class SegmentConfig(StageSettings):
    """Settings of `segment` (each field's help is its metadata: `sas-pipe segment --help`;
    docs/segment.md gives each default and its reason)."""

    SECTION = "segment"

    features_dir: Path | None = setting(
        None, "Feature tables to read (default RUN_DIR/features).", option="--features",
        aliases=("--features-dir",))
    abstractions: Path | None = setting(
        None, "Abstraction library TOML (default: the run's robot's packaged library, the 20 for the default robot); one model each.")
    n_rbf: int = setting(
        40, "RBF budget per model, shared equally by its sensor variables (plus one "
        "constant): the same setting as select's n_rbf (Basis.rbf's budget), with a smaller "
        "default than select's 200 because the search costs O(N^2) per hypothesis, model and "
        "step (docs/segment.md).")
    width_spacings: float = setting(
        DEFAULT_WIDTH_SPACINGS, "RBF standard deviation, in centre spacings (as select's).")
    cutoff_widths: float = setting(
        DEFAULT_CUTOFF_WIDTHS, "RBFs are truncated to zero beyond this many standard "
        "deviations (as select's).")
    reward: str = setting(
        "task", "task: -1 a step and --goal-reward more on the demonstration's last step; "
        "column: the table's reward column.", choices=REWARDS)
    goal_reward: float = setting(
        1000.0, "The task's goal reward (--reward task).")
    max_particles: int = setting(
        30, "Changepoint hypotheses kept per step (the particle filter's bound).",
        option="--particles", aliases=("--max-particles",))
    min_segment_steps: int = setting(10, "No segment is shorter (control steps).")
    expected_segment_steps: float = setting(
        200.0, "Mean of the geometric prior on segment length (control steps).")
    weight_precision: float = setting(
        1e-4, "Prior precision of the basis weights, in units of the inverse noise variance.")
    constant_precision: float = setting(
        1e-8, "Prior precision of the constant, in units of the inverse noise variance (near "
        "zero: a free offset).")
    motor_constant_precision: float = setting(
        1e-4, "Prior precision of the motor regression's constant (--motor-basis linear, "
        "--motor active, the merge's command levels), in units of the inverse noise "
        "variance: the motor levels lie inside their declared range, so the weights' 1e-4 (a "
        "prior sd of 100 noise sd, at least the range) is enough; the return's near-free 1e-8 "
        "costs each motor column ~7 nats more per segment.")
    noise_shape: float = setting(
        1.0, "Shape of the inverse-gamma prior of the noise variance (the return's, and the "
        "motor columns').")
    noise_scale: float = setting(
        1.0, "Scale of the inverse-gamma prior of the return's noise variance (reward^2).")
    motor_noise_scale: float = setting(
        1e-4, "Prior scale (--motor-variance segment) or variance (known) of the motor "
        "columns' noise, in their declared range's units squared.")
    motor: str = setting(
        "policy", "Motor evidence, the extension: none (CST as published), active (the "
        "segment's program may drive, others idle) or policy (its program's commands "
        "regressed on the model's basis, others idle); docs/segment.md.", choices=MOTOR_MODES)
    return_weight: float = setting(
        0.0, "The return's log evidence is counted this many times (1: CST; below 1 a "
        "tempered likelihood: the return is smooth in time, so its residuals are not "
        "independent and n samples carry less than n samples' evidence; 0: the motor "
        "evidence alone); docs/segment.md.")
    motor_basis: str = setting(
        "linear", "The basis the motor levels are regressed on under --motor policy: the "
        "return's RBF basis (rbf), or the model's state columns, each scaled by its declared "
        "range, and a constant (linear: one linear law per skill, as a PD controller's); "
        "docs/segment.md.", choices=MOTOR_BASES)
    motor_variance: str = setting(
        "known-idle", "The motor columns' noise variance: per segment, integrated out (segment), "
        "or known, --motor-noise-scale, for every column (known) or an idle program's only "
        "(known-idle); docs/segment.md, push->traverse.", choices=MOTOR_VARIANCES)
    merge_min_log_bf: float = setting(
        float("-inf"), "Segments of two demonstrations join one skill only when the log "
        "Bayes factor of one joint fit over two separate ones exceeds this (-inf: no "
        "threshold, the Bayes factor only ranks the alignments; docs/segment.md, "
        "\"Merging\").")
    merge_on: str = setting(
        "commands", "Segments of several demonstrations share a skill when their abstraction "
        "(CST) or only their motor program is the same (motor, commands); commands ranks the "
        "alignments by the Bayes factor of the segments' command levels, the others by their "
        "returns' (docs/segment.md, \"Merging\").", choices=MERGE_ON)
    merge_join_z: float = setting(
        3.0, "Consecutive segments of a demonstration are one skill when no command level "
        "jumps at the cut between them: the largest jump, each level's line through the "
        "last and the first 8 steps extrapolated to the cut, over its standard error, below "
        "this (a controller entering or leaving saturation, or settling, keeps its command "
        "continuous; a new controller or set-point moves it); 0: every segment its own skill "
        "(docs/segment.md, \"Merging\").")
    merge_join_by: str = setting(
        "length", "The jump below which --merge-join-z's cuts are continuous: fixed, "
        "--merge-join-z itself; length, sqrt(2 ln n) of the two segments' n steps (about the "
        "largest of n noise jumps: 3.0 at 90 steps, 3.4 at 300); --merge-join-z 0 joins "
        "nothing either way (docs/segment.md, \"Merging\").", choices=MERGE_JOIN_BY)
    merge_occasional_share: float = setting(
        0.5, "A skill found in fewer than this share of the demonstrations, next to one skill "
        "of its program in every visit, takes that skill's name (an occasional cut inside it; "
        "of several such neighbours, the one with the smallest median jump across the cuts); "
        "0: off (docs/segment.md, \"Merging\").")
    merge_recurrent_sd: float = setting(
        3.0, "Two skills passed between with a jump are one skill when the jump recurs inside "
        "one of them: a cut inside it (that jumps too, in any demonstration) with every "
        "command level before and after it within this many motor noise sd "
        "(sqrt(--motor-noise-scale)) of the cut's, in more than half the cuts between them "
        "(the others continuous); 0: off (docs/segment.md, \"Merging\").")
    merge_align_margin: float = setting(
        3.0, "Each demonstration's cuts are aligned, in order, to the skill boundaries of the "
        "skills at least half the demonstrations have (the command levels at a skill's entry "
        "and exit); a stretch of its segments takes the alignment's names when they explain "
        "its cuts better by more than this many nats (log likelihood ratio); inf: off "
        "(docs/segment.md, \"Merging\").")
    first_level: str = setting(
        "next", "The command levels of a demonstration's first step, in force before its first "
        "command (the level of step t is the one in force during it, set at step t - 1), are "
        "taken as the second step's (next), so no law is asked to explain the level the log "
        "starts from; recorded: as logged (docs/segment.md, \"The first step\").",
        choices=FIRST_LEVELS)
    settle_z: float = setting(
        3.0, "A cut is dropped where a command settles into its noise: the command continuous "
        "across it (its jump, as --merge-join-z measures it, below this) and nothing driving "
        "after it (every level's RMS below --driver-active-frac of its range); 0: every cut "
        "the search finds is kept (docs/segment.md, \"Settling\").")
    smooth_f: float = setting(
        0.0, "A cut is dropped where the commands are one smooth curve: over up to 60 steps "
        "each side (within its two segments), two straight lines in time explain the levels "
        "by less than this (chi-square, one degree of freedom) better than one quadratic; "
        "0: off (docs/segment.md, \"Smooth laws\").")
    consolidate: str = setting(
        "none", "After the search, merge adjacent segments whose split the return's (return) "
        "or the return's and motor evidence together (total) does not support by "
        "--consolidate-min-log-bf nats; none: keep every changepoint.", choices=CONSOLIDATE)
    consolidate_min_log_bf: float = setting(
        0.0, "A changepoint is kept only when its log Bayes factor (the split against one "
        "segment) is at least this (nats).")
    same_program_penalty: float = setting(
        0.0, "Extra prior cost (nats) of a changepoint that keeps the motor program (the new "
        "segment's model drives the same program as the previous one's); 0: CST's prior.")
    driver_penalty: float = setting(
        0.0, "Extra prior cost (nats) of a changepoint whose segments on either side have the "
        "same driving set (read from the commands, not the model); 0: off. Not together with "
        "--same-program-penalty.")
    driver_unit: str = setting(
        "program", "The driving set is made of motor programs or of single command levels.",
        choices=DRIVER_UNITS)
    driver_active_frac: float = setting(
        0.05, "A level drives in a segment when its RMS over max(|lo|, |hi|) of its range "
        "exceeds this (select's motor_active_frac rule).")
    driver_idle: str = setting(
        "set", "A segment in which nothing drives: its own (empty) driving set, or penalised "
        "(a changepoint next to it costs --driver-penalty too).", choices=DRIVER_IDLE)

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
        for name in ("weight_precision", "constant_precision", "motor_constant_precision",
                     "noise_shape", "noise_scale",
                     "motor_noise_scale", "width_spacings", "cutoff_widths"):
            if not getattr(self, name) > 0:
                raise ConfigError(name, getattr(self, name), "a positive number")
        if self.merge_on not in MERGE_ON:
            raise ConfigError("merge_on", self.merge_on, f"one of {', '.join(MERGE_ON)}")
        if self.first_level not in FIRST_LEVELS:
            raise ConfigError("first_level", self.first_level, f"one of {', '.join(FIRST_LEVELS)}")
        if self.merge_join_by not in MERGE_JOIN_BY:
            raise ConfigError("merge_join_by", self.merge_join_by,
                              f"one of {', '.join(MERGE_JOIN_BY)}")
        if (isinstance(self.merge_join_z, bool)
                or not isinstance(self.merge_join_z, (int, float))
                or not math.isfinite(self.merge_join_z) or self.merge_join_z < 0):
            raise ConfigError("merge_join_z", self.merge_join_z, "a finite number >= 0")
        if (isinstance(self.merge_occasional_share, bool)
                or not isinstance(self.merge_occasional_share, (int, float))
                or not 0 <= self.merge_occasional_share <= 1):
            raise ConfigError("merge_occasional_share", self.merge_occasional_share,
                              "a number from 0 to 1")
        if (isinstance(self.merge_recurrent_sd, bool)
                or not isinstance(self.merge_recurrent_sd, (int, float))
                or not math.isfinite(self.merge_recurrent_sd) or self.merge_recurrent_sd < 0):
            raise ConfigError("merge_recurrent_sd", self.merge_recurrent_sd,
                              "a finite number >= 0")
        if (isinstance(self.merge_align_margin, bool)
                or not isinstance(self.merge_align_margin, (int, float))
                or math.isnan(self.merge_align_margin) or self.merge_align_margin < 0):
            raise ConfigError("merge_align_margin", self.merge_align_margin,
                              "a number >= 0 (nats), or inf (off)")
        if (isinstance(self.settle_z, bool) or not isinstance(self.settle_z, (int, float))
                or not math.isfinite(self.settle_z) or self.settle_z < 0):
            raise ConfigError("settle_z", self.settle_z, "a finite number >= 0")
        if (isinstance(self.smooth_f, bool) or not isinstance(self.smooth_f, (int, float))
                or not math.isfinite(self.smooth_f) or self.smooth_f < 0):
            raise ConfigError("smooth_f", self.smooth_f, "a finite number >= 0")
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
        if (isinstance(self.return_weight, bool)
                or not isinstance(self.return_weight, (int, float))
                or not 0 <= self.return_weight <= 1):
            raise ConfigError("return_weight", self.return_weight, "a number in [0, 1]")
        if self.return_weight == 0 and self.motor == "none":
            raise ConfigError("return_weight", self.return_weight,
                              "> 0 with motor 'none' (nothing would be explained)")
        if self.motor_basis not in MOTOR_BASES:
            raise ConfigError("motor_basis", self.motor_basis, f"one of {', '.join(MOTOR_BASES)}")
        if self.motor_variance not in MOTOR_VARIANCES:
            raise ConfigError("motor_variance", self.motor_variance,
                              f"one of {', '.join(MOTOR_VARIANCES)}")

    @property
    def return_prior(self) -> RegressionPrior:
        return RegressionPrior(self.weight_precision, self.constant_precision,
                               self.noise_shape, self.noise_scale)

    @property
    def motor_prior(self) -> RegressionPrior:
        return RegressionPrior(self.weight_precision, self.motor_constant_precision,
                               self.noise_shape, self.motor_noise_scale)

    @property
    def changepoints(self) -> ChangepointSettings:
        return ChangepointSettings(self.max_particles, self.min_segment_steps,
                                   self.expected_segment_steps, self.return_prior,
                                   self.motor_prior, self.motor, self.motor_variance,
                                   float(self.same_program_penalty),
                                   float(self.driver_penalty), float(self.driver_active_frac),
                                   self.driver_idle, float(self.return_weight))

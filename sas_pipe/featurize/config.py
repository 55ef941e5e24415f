"""featurize's configuration: which topic feeds which role, which library, which programs."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from sas_pipe.errors import ConfigError
from sas_pipe.logs.lerobot import ColumnMapError, check_columns
from sas_pipe.programs.program import ROLE_JOINT_STATES, ROLE_SEGMENT, ROLE_TYPES
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS
from sas_pipe.settings import StageSettings, setting

# the default robot's topics (a log from elsewhere maps its own with --topic ROLE=/topic)
DEFAULT_TOPICS: Mapping[str, str] = ROBOTS[DEFAULT_ROBOT].topics

# The step clock of `--clock auto`: the segment topic where a log has it, else the joint
# states (DESIGN.md, "the segment topic if present, else the joint states").
CLOCK_AUTO = "auto"
AUTO_CLOCK_ROLES = (ROLE_SEGMENT, ROLE_JOINT_STATES)
# A fixed-rate clock, `rate:<Hz>` (--clock-rate-hz): ticks, not a topic's messages.
RATE_CLOCK_PREFIX = "rate:"
MAX_CLOCK_RATE_HZ = 10_000.0


@dataclass(frozen=True)
class FeaturizeConfig(StageSettings):
    """Settings of the featurize stage (each field's help is its metadata)."""

    SECTION = "featurize"

    topics: Mapping[str, str] = setting(
        default_factory=dict, help="Role -> topic (roles: segment, joint_states, sonar, "
        "camera, cmd_vel, arm_command), e.g. camera=/spangle/camera/right/image/compressed; "
        "missing roles take the run's robot's topics (its record manifest's; the default robot's for logs from elsewhere). The segment topic carries the recorded labels "
        "(a sas_pipe_msgs/Segment, or a std_msgs/String naming the skill); a log without it "
        "leaves them null.", option="--topic")
    clock: str = setting(
        CLOCK_AUTO, "The role whose messages are the control steps: one table row per message "
        "on its topic. auto: the segment topic where the log has messages on it, else the "
        "joint states (DESIGN.md); a role names one clock for every log.",
        choices=(CLOCK_AUTO, *ROLE_TYPES))
    clock_rate_hz: float | None = setting(
        None, "Steps at a fixed rate instead of a topic's messages (Hz): rows at 0, 1/rate, "
        "... s from the log's start to its last input message, each with the latest message of "
        "every input at that time (for a log whose topics run at other rates than the "
        "control's). Not with --clock other than auto.")
    abstractions: Path | None = setting(
        None, "Abstraction library TOML (default: the run's robot's packaged library, the 20 for the default robot). Only the programs it "
        "uses are run.")
    all_programs: bool = setting(
        False, "Run every registered program, whatever the library uses.")
    lerobot: Mapping[str, str] = setting(
        default_factory=dict, help="For a LeRobot dataset given with --logs: input -> its "
        "column, e.g. joint_states.position='observation.state[{name}]' (the feature's entries "
        "by name, {name} the joint) or camera=observation.images.left; keys replace single "
        "entries of the dataset's own map (sas-pipe's exports) or of sas-pipe's export layout "
        "(docs/export.md).", option="--lerobot-column")

    def __post_init__(self) -> None:
        unknown = set(self.topics) - set(ROLE_TYPES)
        if unknown:
            raise ConfigError("featurize.topics", sorted(unknown),
                              f"roles among {', '.join(ROLE_TYPES)}")
        for role, topic in self.topics.items():
            if not isinstance(topic, str) or not topic.startswith("/"):
                raise ConfigError(f"featurize.topics.{role}", topic, "a topic name such as "
                                  f"{DEFAULT_TOPICS[role]!r}")
        object.__setattr__(self, "topics", {**DEFAULT_TOPICS, **self.topics})
        try:
            object.__setattr__(self, "lerobot", check_columns(self.lerobot))
        except ColumnMapError as exc:
            raise ConfigError(f"featurize.lerobot.{exc.key}", exc.spec, exc.expected) from None
        if self.clock != CLOCK_AUTO and self.clock not in ROLE_TYPES:
            raise ConfigError("featurize.clock", self.clock,
                              f"auto or a role among {', '.join(ROLE_TYPES)}")
        if self.clock_rate_hz is not None:
            if not 0 < self.clock_rate_hz <= MAX_CLOCK_RATE_HZ:
                raise ConfigError("featurize.clock_rate_hz", self.clock_rate_hz,
                                  f"a rate in (0, {MAX_CLOCK_RATE_HZ:g}] Hz")
            if self.clock != CLOCK_AUTO:
                raise ConfigError("featurize.clock", self.clock, "auto (the default) with "
                                  "--clock-rate-hz: the steps are the rate's, not a topic's")

    @property
    def step_clock(self) -> str:
        """The clock as featurize_log takes it: a role, auto, or `rate:<Hz>`."""
        return (self.clock if self.clock_rate_hz is None
                else f"{RATE_CLOCK_PREFIX}{self.clock_rate_hz:g}")

"""The step API every abstraction program implements, offline and online alike.

A program is fed the messages of one control step (`update(role, msg)`, any order, any subset:
it keeps the latest message of each role it reads) and then asked for that step's features
(`features()`). The offline featurizer replays a log through exactly this API, and a fitted
policy running in the simulator (one control step at a time) uses the same code, so the two can
never disagree about what a feature means.

Messages are ROS 2 messages as the logs' decoder returns them (`sas_pipe.logs.decode`, the
rosbags typestore: attribute access, `msg.ranges`, `msg.linear.x`, numeric sequences as numpy
arrays); anything with the same attributes works (see `as_message`).
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cached_property
from types import SimpleNamespace
from typing import Any, ClassVar

from sas_pipe.constants import MOTOR_PREFIX, SENSOR_PREFIX
from sas_pipe.errors import SasPipeError
from sas_pipe.programs.params import ProgramParameterError, parameters_of

# Roles: what a program reads, independent of topic names. The config maps each role to a
# topic (the robot's by default), so another robot with the same ROS 2 types needs no code change.
ROLE_SEGMENT = "segment"
ROLE_JOINT_STATES = "joint_states"
ROLE_SONAR = "sonar"
ROLE_CAMERA = "camera"
ROLE_CMD_VEL = "cmd_vel"
ROLE_ARM_COMMAND = "arm_command"

# The ROS 2 type each role must carry (checked against the log's channel schema): the roles'
# contract with any robot (tests/robot checks Spangle's topics carry them).
ROLE_TYPES: dict[str, str] = {
    ROLE_SEGMENT: "sas_pipe_msgs/msg/Segment",
    ROLE_JOINT_STATES: "sensor_msgs/msg/JointState",
    ROLE_SONAR: "sensor_msgs/msg/LaserScan",
    ROLE_CAMERA: "sensor_msgs/msg/CompressedImage",
    ROLE_CMD_VEL: "geometry_msgs/msg/Twist",
    ROLE_ARM_COMMAND: "sensor_msgs/msg/JointState",
}

# Types a role may carry instead: a robot's own skill-label topic, a std_msgs/String naming the
# skill (the visits of the label are counted for segment_index; no controller phase). It is
# sampled, never the step clock under --clock auto: such topics are often published only when
# the skill changes.
LABEL_STRING_TYPE = "std_msgs/msg/String"
ROLE_ALTERNATIVE_TYPES: dict[str, tuple[str, ...]] = {ROLE_SEGMENT: (LABEL_STRING_TYPE,)}


def role_accepts(role: str, msgtype: str | None) -> bool:
    """Whether a channel of `msgtype` can feed `role`."""
    return msgtype == ROLE_TYPES[role] or msgtype in ROLE_ALTERNATIVE_TYPES.get(role, ())


Range = tuple[float, float]
Features = dict[str, float | None]


class ProgramInputError(SasPipeError):
    """A message a program was fed cannot be used (wrong content, undecodable image)."""

    def __init__(self, program: str, role: str, problem: str):
        self.program, self.role, self.problem = program, role, problem
        super().__init__(f"{program} ({role}): {problem}")


class Program:
    """Base of sensor and motor programs.

    Subclasses set `name`, `kind` ("sensor" or "motor"), `roles` (the inputs they read),
    optionally `bindings` (e.g. the blob program's "door", "handle", "wrist"; one instance per
    binding; `binding_names` when the parameters decide them), and implement `_ranges()`,
    `update()` and either `features()` (a dict by column name) or `feature_values()` (a list
    in `columns()` order: featurize's rows, built without a dict per step; `features()` then
    follows from it).

    params: the program's robot-specific parameters (sas_pipe.programs.params: the library
    file's table of its name; default the packaged library's); `inherits` names a program of
    the same kind whose table fills the keys its own lacks.
    """

    name: ClassVar[str]
    kind: ClassVar[str]
    roles: ClassVar[tuple[str, ...]]
    bindings: ClassVar[tuple[str, ...]] = ()
    inherits: ClassVar[str | None] = None

    def __init__(self, binding: str | None = None,
                 params: Mapping[str, Any] | None = None) -> None:
        self.params = (dict(params) if params is not None
                       else parameters_of(self.kind, self.name, inherits=self.inherits))
        self.configure()
        allowed = self.binding_names(self.params)
        if allowed and binding not in allowed:
            raise ValueError(f"program {self.name!r} needs a binding, one of "
                             f"{', '.join(allowed)}; got {binding!r}")
        if not allowed and binding is not None:
            raise ValueError(f"program {self.name!r} takes no binding, got {binding!r}")
        self.binding = binding
        self.reset()

    @classmethod
    def binding_names(cls, params: Mapping[str, Any]) -> tuple[str, ...]:
        """The bindings (one instance each) under these parameters (default `bindings`)."""
        return cls.bindings

    def configure(self) -> None:
        """Read and check `self.params` (a program with parameters overrides this)."""

    def param(self, key: str) -> Any:
        """Parameter `key`; a one-line error naming the library table if it is missing."""
        try:
            return self.params[key]
        except KeyError:
            raise ProgramParameterError(self.kind, self.name, key, "is missing") from None

    @cached_property
    def prefix(self) -> str:
        """Column prefix, e.g. 's.blob.door.' or 'm.navigation.' (built once: every feature of
        every step is named with it)."""
        base = SENSOR_PREFIX if self.kind == "sensor" else MOTOR_PREFIX
        return f"{base}{self.name}." + (f"{self.binding}." if self.binding else "")

    @property
    def column_stem(self) -> str:
        """The program as its columns name it: 'blob.door' of 's.blob.door.x', 'navigation'."""
        return self.name + (f".{self.binding}" if self.binding else "")

    @property
    def label(self) -> str:
        """'sensor blob[door]', for messages."""
        return f"{self.kind} {self.name}" + (f"[{self.binding}]" if self.binding else "")

    def columns(self) -> dict[str, Range]:
        """Column name -> declared [lo, hi], in table order. Never reads data."""
        return {self.prefix + k: (float(lo), float(hi)) for k, (lo, hi) in self._ranges().items()}

    def _ranges(self) -> dict[str, Range]:
        raise NotImplementedError

    def reset(self) -> None:
        """Forget every message seen (start of a new demonstration)."""

    def update(self, role: str, msg: Any) -> None:
        raise NotImplementedError

    def end_step(self) -> None:
        """The step's features have been taken: what was commanded in it is in force from now
        on (motor programs keep the command level; sensor programs need nothing)."""

    def features(self) -> Features:
        """This step's features, keyed by the full column names; None where there is no reading."""
        return dict(zip(self._column_names, self.feature_values()))

    def feature_values(self) -> list[float | None]:
        """This step's features as a list in `columns()` order (None: no reading)."""
        if type(self).features is Program.features:
            raise NotImplementedError(f"{type(self).__name__} implements neither features() "
                                      "nor feature_values()")
        values = self.features()
        return [values[c] for c in self._column_names]

    @cached_property
    def _column_names(self) -> tuple[str, ...]:
        return tuple(self.columns())


def as_message(value: Any) -> Any:
    """A plain dict (shaped like the ROS 2 type) -> an object with the decoder's attribute access.

    For running programs online on messages built in Python rather than decoded from a log.
    """
    if isinstance(value, Mapping):
        return SimpleNamespace(**{k: as_message(v) for k, v in value.items()})
    if isinstance(value, list):
        return [as_message(v) for v in value]
    return value

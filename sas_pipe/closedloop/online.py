"""Sensors -> the recorder's messages -> the abstraction programs, one control step at a time.

The messages are built by the recorder's own `McapSink.control_step` (the code that writes
every log), only on the channels the programs read, and reach a `StepFeaturizer`, the object
featurize's offline loop drives, as the objects featurize would read back from a log of this
rollout: each message is made the typestore's message object directly (`as_read`: the values
a CDR round trip gives, float32 fields rounded to float32, sequences as numpy arrays), without
encoding to CDR and decoding again, and a camera frame is encoded as BMP, not PNG (lossless
both: the programs decode the same pixels). `OnlineFeatures(direct=False)` takes the log's
own path instead (PNG, CDR, the logs' decoder): the reference the direct path is checked
against. Only the sensors whose messages are read are read: no sonar rays without a sonar
program, no contact queries without a contact reader, only the cameras read rendered.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import numpy as np
from mcap.records import Schema
from rosbags.interfaces import Nodetype

from sas_pipe.errors import ConfigError
from sas_pipe.logs import LogWriter, decode, open_log, typestore
from sas_pipe.programs.program import ROLE_SEGMENT, Features
from sas_pipe.programs.step import StepFeaturizer
from sas_pipe.robot.interface import Episode, Robot
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS


class _Capture:
    """The part of an mcap Writer that McapSink uses, keeping the step's messages in memory."""

    def __init__(self) -> None:
        self.schemas: dict[int, Schema] = {}
        self.channel_schema: dict[int, tuple[str, int]] = {}
        self.messages: list[tuple[int, bytes]] = []

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self.schemas) + 1
        self.schemas[sid] = Schema(id=sid, name=name, encoding=encoding, data=data)
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        cid = len(self.channel_schema) + 1
        self.channel_schema[cid] = (topic, schema_id)
        return cid

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        self.messages.append((channel_id, data))


# CDR's base types as a decoded message holds them: numeric sequences as numpy arrays of these
ARRAY_DTYPES = {"bool": np.bool_, "byte": np.uint8, "char": np.uint8, "octet": np.uint8,
                "int8": np.int8, "uint8": np.uint8, "int16": np.int16, "uint16": np.uint16,
                "int32": np.int32, "uint32": np.uint32, "int64": np.int64,
                "uint64": np.uint64, "float32": np.float32, "float64": np.float64}


# base types' scalars as the decoder gives them (Python floats, ints, bools, strs)
SCALARS: dict[str, Callable[[Any], Any]] = {
    "float32": lambda v: float(np.float32(v)), "float64": float, "bool": bool, "string": str,
    **{t: int for t in ARRAY_DTYPES if t not in ("bool", "float32", "float64")}}

_FLOAT32: dict[float, float] = {}   # float -> float(np.float32(it)), of the values seen


def _float32(v: Any) -> float:
    """float(np.float32(v)), remembered for Python floats: a message's float32 fields are
    mostly the same few constants every control step (a scan's angles and limits). Zeros are
    converted every time (0.0 and -0.0 are one key); the memo is emptied past 4096 values."""
    if type(v) is not float or not v:
        return float(np.float32(v))
    out = _FLOAT32.get(v)
    if out is None:
        if len(_FLOAT32) >= 4096:
            _FLOAT32.clear()
        out = _FLOAT32[v] = float(np.float32(v))
    return out


def _array(dtype: Any) -> Callable[[Any], np.ndarray]:
    return lambda v: (np.frombuffer(v, dtype).copy() if isinstance(v, bytes)
                      else np.array(v, dtype=dtype))


# the scalar conversions a generated converter calls by name (Python's own types inline)
_INLINE = {"float64": "float", "bool": "bool", "string": "str", "float32": "_float32",
           **{t: "int" for t in ARRAY_DTYPES if t not in ("bool", "float32", "float64")}}


@functools.cache
def _converter(msgtype: str) -> Callable[[Any], Any]:
    """msgtype's dict -> message object: one generated function per type that reads and
    converts every field in one expression (a few messages every control step, where a
    loop over per-field conversion functions costs several times the conversions)."""
    store = typestore()
    cls = store.types[msgtype]
    env: dict[str, Any] = {"_cls": cls, "_float32": _float32}
    args: list[tuple[str, str]] = []
    for i, (name, (nodetype, arg)) in enumerate(store.fielddefs[msgtype][1]):
        field = f"value[{name!r}]"
        if nodetype == Nodetype.NAME:
            env[f"_c{i}"] = _converter(arg)
            expr = f"_c{i}({field})"
        elif nodetype in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            (subtype, subarg), _ = arg
            if subtype == Nodetype.BASE and subarg[0] in ARRAY_DTYPES:
                env[f"_c{i}"] = _array(ARRAY_DTYPES[subarg[0]])
                expr = f"_c{i}({field})"
            else:
                env[f"_c{i}"] = (SCALARS[subarg[0]] if subtype == Nodetype.BASE
                                 else _converter(subarg))
                expr = f"[_c{i}(x) for x in {field}]"
        else:
            expr = f"{_INLINE[arg[0]]}({field})"
        args.append((name, expr))
    names = [name for name, _ in args]
    positional = [f.name for f in dataclasses.fields(cls)][:len(names)] == names
    call = (", ".join(expr for _, expr in args) if positional
            else "**{" + ", ".join(f"{name!r}: {expr}" for name, expr in args) + "}")
    exec(f"def convert(value):\n    return _cls({call})\n", env)   # noqa: S102
    return env["convert"]


def as_read(msgtype: str, value: Any) -> Any:
    """A message dict shaped like `msgtype` (the recorder's) -> the typestore's message object
    that decoding its CDR bytes gives (`sas_pipe.logs.decode`): the same classes, the same
    values bit for bit (float32 fields rounded to float32, numeric sequences as numpy arrays
    of their type), without the round trip."""
    return _converter(msgtype)(value)


class _Collect(LogWriter):
    """A LogWriter that keeps each message as the reader's object (`as_read`), unencoded."""

    def __init__(self, output: Any) -> None:
        super().__init__(output)
        self.messages: list[tuple[str, Any]] = []

    def write(self, topic: str, message: Any, t_s: float) -> None:
        self.messages.append((topic, as_read(self.topic_types[topic], message)))


def prime(featurizer: StepFeaturizer, log_path, before_ns: int) -> int:
    """Replay the log's messages on `featurizer`'s input topics logged before `before_ns`
    (since the log's start), step by step as featurize does (`end_step` at each new log time),
    so that at a segment's start the programs hold what featurize's replay holds there: the
    latest frame of a camera slower than the control rate, the motor programs' levels in force
    (the last command before the start), and the state history of a program that keeps one
    (the sonar hole's track). Returns the number of messages fed."""
    if before_ns <= 0:
        return 0
    n, current = 0, None
    with open_log(log_path) as log:
        for topic, t_ns, msg in log.messages(featurizer.input_topics, stop_ns=before_ns):
            if current is not None and t_ns != current:
                featurizer.end_step()
            current = t_ns
            featurizer.update(topic, msg)
            n += 1
    if current is not None:
        featurizer.end_step()
    return n


class OnlineFeatures:
    """Reads `ep`'s sensors each step and returns the featurizer's features.

    featurizer: a StepFeaturizer over sensor programs and motor programs; only its input
    topics are built and fed, and only the sensors they carry are read (a camera only when a
    program reads its topic). all_cameras: every sensor is read and both cameras rendered, as
    the recorder does (the messages are also logged). direct: the messages as `as_read` makes
    them, BMP frames; False: through PNG, CDR and the logs' decoder (module docstring).
    Per control step: `step()` feeds the step's sensor messages and returns the features (a
    motor program's m is the level in force; its a is None, nothing is commanded yet), then
    `command()` feeds the command the policy sent and closes the step, exactly as featurize
    replays a log of it.
    """

    def __init__(self, ep: Episode, featurizer: StepFeaturizer, demo_id: str,
                 all_cameras: bool = False, direct: bool = True, *,
                 robot: Robot | None = None) -> None:
        robot = robot or ROBOTS[DEFAULT_ROBOT]   # the episode's robot (default: the default)
        self.ep, self.featurizer, self.direct = ep, featurizer, direct
        self._capture = _Capture()
        if direct:
            self._collect = _Collect(self._capture)
            self._sink = robot.sink(self._collect, demo_id, ep.seed, ep.cfg, image_format="bmp")
        else:
            self._sink = robot.sink(self._capture, demo_id, ep.seed, ep.cfg)
        inputs = featurizer.input_topics
        written = {topic for topic, _ in self._capture.channel_schema.values()}
        unknown = sorted(t for t in inputs if t not in written)
        if unknown:   # a featurize topic config for another robot: nothing would be fed
            raise ConfigError(f"featurize.topics.{inputs[unknown[0]]}", unknown[0],
                              "a topic the simulator publishes: " + ", ".join(sorted(written)))
        # what the policy sends, not what it observes
        commands = {featurizer.topics[r] for r in robot.command_roles if r in featurizer.topics}
        self._wanted = {cid for cid, (topic, _) in self._capture.channel_schema.items()
                        if topic in inputs and topic not in commands}
        self._commands = {cid for cid, (topic, _) in self._capture.channel_schema.items()
                          if topic in inputs and topic in commands}
        # channel id -> topic of every channel the sink writes (`messages(wanted=)` takes ids)
        self.channels = {cid: topic for cid, (topic, _) in self._capture.channel_schema.items()}
        # the topics of the two channel sets fed every control step, made once
        self._wanted_topics = {self.channels[c] for c in self._wanted}
        # The segment clock's message, when no program reads it, only sets the featurizer's
        # own segment labels, which a rollout never reads and which stay what they are while
        # the episode's skill does: fed on the first step and when the skill changes.
        label = featurizer.topics[ROLE_SEGMENT]
        self._label_topic = None if featurizer.feeds_programs(label) else label
        self._unlabelled = self._wanted_topics - {label}
        self._unlabelled_ids = {c for c in self._wanted if self.channels[c] != label}
        self._labelled_skill: Any = None
        self._command_topics = {self.channels[c] for c in self._commands}
        # Rendering dominates the cost of a step, so only the cameras a program reads are
        # rendered (all of them when the messages are also logged: `all_cameras`); the sonar's
        # rays and the contact queries were most of the rest: read only when their messages
        # are.
        self.sides = tuple(s for s, t in robot.camera_topics.items()
                           if all_cameras or t in inputs)
        self.needs_camera = bool(self.sides)
        # the topics whose sensors are read (None: all, as the recorder reads them)
        self.read_topics: frozenset[str] | None = None if all_cameras else frozenset(inputs)
        featurizer.reset()

    def observe(self, step: int) -> Any:
        """The robot's observation at `step` (`Episode.observation`), reading only the sensors
        whose topics a program reads (the others None) and rendering only those cameras."""
        return self.ep.observation(step, self.sides, self.read_topics)

    def messages(self, data: Any, wanted: set[int] | None = None) -> list[tuple[str, Any]]:
        """(topic, message as a log's reader gives it) of the step, for the featurizer's
        sensor input topics (or the channels `wanted`), in the order the recorder writes
        them."""
        wanted = self._wanted if wanted is None else wanted
        topics = (self._wanted_topics if wanted is self._wanted
                  else self._command_topics if wanted is self._commands
                  else {self.channels[c] for c in wanted})
        return self._messages(data, topics, wanted)

    def _messages(self, data: Any, topics: set[str], wanted: set[int]
                  ) -> list[tuple[str, Any]]:
        """`messages` of the channels on `topics` (their ids `wanted`, for the CDR path)."""
        if self.direct:
            self._collect.messages.clear()
            self._sink.control_step(self.ep, data, topics)
            return list(self._collect.messages)
        self._capture.messages.clear()
        # only the wanted channels' messages are built and encoded (the same bytes)
        self._sink.control_step(self.ep, data, topics)
        out = []
        for cid, raw in self._capture.messages:
            if cid not in wanted:
                continue
            topic, sid = self._capture.channel_schema[cid]
            out.append((topic, decode(self._capture.schemas[sid].name, raw)))
        return out

    def step(self, step: int) -> tuple[Any, Features]:
        """Observe, feed every sensor message of the step, return (observation, features)
        (the segment clock's only when it can change something: `__init__`)."""
        data = self.observe(step)
        skill = self.ep.skill
        if self._label_topic is not None and skill == self._labelled_skill:
            messages = self._messages(data, self._unlabelled, self._unlabelled_ids)
        else:
            messages = self.messages(data)
            self._labelled_skill = skill
        for topic, msg in messages:
            self.featurizer.update(topic, msg)
        return data, self.featurizer.features()

    def command(self, data: Any, command: Any) -> None:
        """Feed the step's command messages (as the recorder writes `command`; no images are
        encoded for them) to the motor programs and close the step (`end_step`)."""
        if self._commands:
            sent = data.with_command(command)
            for topic, msg in self.messages(sent, self._commands):
                self.featurizer.update(topic, msg)
        self.featurizer.end_step()

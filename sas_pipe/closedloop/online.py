"""Sensors -> the recorder's messages -> the abstraction programs, one control step at a time.

The messages are built by the recorder's own `McapSink.control_step` (the code that writes
every log), CDR-encoded by it, and decoded again by the logs' decoder, so a program sees
exactly the objects featurize would read back from a log of this rollout. They then go to a
`StepFeaturizer`, the object featurize's offline loop drives.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from mcap.records import Schema

from sas_pipe.errors import ConfigError
from sas_pipe.logs import decode, open_log
from sas_pipe.programs.program import Features
from sas_pipe.programs.step import StepFeaturizer
from sas_pipe.robot.interface import Episode, Robot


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
    topics are decoded and fed. A camera is rendered only when a program reads its topic (or
    all_cameras). Per control step: `step()` feeds the step's sensor messages and returns the
    features (a motor program's m is the level in force; its a is None, nothing is commanded
    yet), then `command()` feeds the command the policy sent and closes the step, exactly as
    featurize replays a log of it.
    """

    def __init__(self, ep: Episode, featurizer: StepFeaturizer, demo_id: str,
                 all_cameras: bool = False, *, robot: Robot) -> None:
        self.ep, self.featurizer = ep, featurizer
        self._capture = _Capture()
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
        # Rendering dominates the cost of a step, so only the cameras a program reads are
        # rendered (all of them when the messages are also logged: `all_cameras`).
        self.sides = tuple(s for s, t in robot.camera_topics.items()
                           if all_cameras or t in inputs)
        self.needs_camera = bool(self.sides)
        featurizer.reset()

    def observe(self, step: int) -> Any:
        """The robot's observation at `step` (`Episode.observation`), rendering only the
        cameras a program reads."""
        return self.ep.observation(step, self.sides)

    def messages(self, data: Any, wanted: set[int] | None = None) -> list[tuple[str, Any]]:
        """(topic, decoded message) of the step, for the featurizer's sensor input topics (or
        the channels `wanted`), in the order the recorder writes them."""
        wanted = self._wanted if wanted is None else wanted
        self._capture.messages.clear()
        # only the wanted channels' messages are built and encoded (the same bytes)
        self._sink.control_step(self.ep, data,
                                {self._capture.channel_schema[c][0] for c in wanted})
        out = []
        for cid, raw in self._capture.messages:
            if cid not in wanted:
                continue
            topic, sid = self._capture.channel_schema[cid]
            out.append((topic, decode(self._capture.schemas[sid].name, raw)))
        return out

    def step(self, step: int) -> tuple[Any, Features]:
        """Observe, feed every sensor message of the step, return (observation, features)."""
        data = self.observe(step)
        for topic, msg in self.messages(data):
            self.featurizer.update(topic, msg)
        return data, self.featurizer.features()

    def command(self, data: Any, command: Any) -> None:
        """Feed the step's command messages (as the recorder writes `command`; no images are
        encoded for them) to the motor programs and close the step (`end_step`)."""
        if self._commands:
            sent = replace(data, command=command, images=None)
            for topic, msg in self.messages(sent, self._commands):
                self.featurizer.update(topic, msg)
        self.featurizer.end_step()

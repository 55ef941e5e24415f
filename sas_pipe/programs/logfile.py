"""Streaming one log as control steps: open, check the channels, replay in time order.

The log is opened with `sas_pipe.logs.open_log` (a bare .mcap or a rosbag2 bag). Only the
channels the programs read are decoded, one message at a time, so a log's camera frames are
never all in memory. Every failure of the log itself (truncated, corrupt, missing or mistyped
channel) becomes an InputFileError naming the log and, where there is one, the channel. The
inputs a log cannot feed are all named in one error: each role, the type it needs, the log's
channels of that type, and the `--topic ROLE=/topic` that would use one of them.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

from sas_pipe.errors import InputFileError
from sas_pipe.logs import Log, LogSource, open_log
from sas_pipe.logs.reader import CDR, unsupported_serialization
from sas_pipe.programs.program import (
    LABEL_STRING_TYPE,
    ROLE_ALTERNATIVE_TYPES,
    ROLE_TYPES,
    role_accepts,
)


@dataclass(frozen=True)
class LogInfo:
    """Step count (messages on the clock topic), the sas_pipe metadata, the id (the log's name)."""

    path: Path
    n_steps: int
    metadata: dict[str, str]
    demo_id: str


def clock_note(role: str) -> str:
    """What to do when the clock role has no messages in a log: another role as the clock."""
    return (f"{role} is the step clock; with --clock joint_states, or another role, the "
            f"control steps are that role's messages and the {role} labels null")


def suggest_topic(role: str, topics: Sequence[str], counts: Mapping[str, int]) -> str:
    """The channel of the role's type most likely meant for it: the most words of the role's
    name in the topic's name (joint_states in /robot/joint_states rather than in
    /robot/arm/joint_command), then the busiest (a stream is usually the most recorded), then
    the first by name."""
    words = set(role.split("_"))

    def score(topic: str) -> tuple[int, int]:
        return len(words & set(topic.replace("/", "_").split("_"))), counts.get(topic, 0)

    return max(sorted(topics), key=score)   # max keeps the first of equal scores


def absent_note(log: Log, topic: str, role: str, taken: Iterable[str]) -> str:
    """Why a role's topic feeds nothing, and the --topic that would map another channel of its
    type (not one in `taken`), for the line that names the programs left out."""
    of_type = [t for t, ty in log.topics.items() if ty == ROLE_TYPES[role]
               and t not in set(taken) and log.counts.get(t)]
    why = f"no channel {topic}" if topic not in log.topics else f"no messages on {topic}"
    fix = f"; --topic {role}={suggest_topic(role, of_type, log.counts)}" if of_type else ""
    return f"{role}: {why}{fix}"


def check_inputs(log: Log, inputs: Mapping[str, str], clock: str | None = None) -> None:
    """InputFileError unless every topic of `inputs` (topic -> role) is in the log with its
    role's type, in CDR, with messages. Every role without its channel is named in one error,
    with the channels of the log that have the role's type and the option that maps one.
    clock: the step clock's role when it may be replaced by another (`--clock`, said in the
    error when the log cannot feed it)."""
    unfed: list[str] = []
    fixes: list[str] = []
    hopeless: list[str] = []
    suggested: set[str] = set()
    reclock = False   # the clock can be another role
    order = list(ROLE_TYPES)
    for topic, role in sorted(inputs.items(), key=lambda x: order.index(x[1])):
        need, got = ROLE_TYPES[role], log.topics.get(topic)
        if role_accepts(role, got):
            continue
        # channels of the role's own type only: a String that could be a skill label is as
        # likely a chatter topic, so it is never suggested for the labels
        of_type = sorted(t for t, ty in log.topics.items() if ty == need)
        why = f"no channel {topic}" if got is None else f"{topic} is a {got}"
        listed = (f"the log's {need} channels: {', '.join(of_type)}" if of_type
                  else f"the log has no {need} channel")
        accepted = " or ".join((need, *ROLE_ALTERNATIVE_TYPES.get(role, ())))
        unfed.append(f"{role} needs {accepted} ({why}; {listed})")
        # not already another role's topic, nor suggested for another role
        free = [t for t in of_type if t not in inputs and t not in suggested]
        if free:
            pick = suggest_topic(role, free, log.counts)
            suggested.add(pick)
            fixes.append(f"--topic {role}={pick}")
        elif role == clock:
            reclock = True
        else:
            hopeless.append(role)
    if unfed:
        fixes += ["--clock joint_states"] if reclock else []
        fix = f"; to use the log's channels: {' '.join(fixes)}" if fixes else ""
        cannot = (f"; no other channel of this log can feed {', '.join(hopeless)}"
                  if hopeless else "")
        if reclock:
            cannot += f" ({clock_note(clock or '')})"
        raise InputFileError(log.path, f"{len(unfed)} input(s) missing: {'; '.join(unfed)}"
                             f"{fix}{cannot}")
    for topic, role in inputs.items():
        encoding = log.encodings.get(topic, CDR)
        if encoding != CDR:
            raise unsupported_serialization(log.path, [topic], encoding)
        if not log.counts.get(topic):
            # Every row would read as "no reading" (null), which looks like a blob
            # out of view or an idle motor, not like a sensor that never logged.
            note = f" ({clock_note(role)})" if role == clock else ""
            raise InputFileError(log.path, f"channel {topic} ({role}) has no messages{note}")


class LogStream:
    """An open log checked against `inputs` (topic -> role); iterate with `messages()`, then
    `close()` (or use it as a context manager).

    optional: topics of `inputs` the log may lack (no channel, or one without messages): they
    are left out of the inputs and listed in `absent`; droppable: likewise, where the log has
    its clock (the programs that read them are then left out by the caller). The clock may not be one of them: a log
    without messages on its clock is an error that names `--clock`. clock_topic may be a list
    of candidates in order (`--clock auto`): the first with messages is `clock_topic`, and
    where none has any, the first that is not optional; an empty list: a fixed-rate clock
    (`clock_topic` None, `info.n_steps` 0 until the replay counts the ticks)."""

    def __init__(self, path: Path | LogSource, inputs: Mapping[str, str],
                 clock_topic: str | Sequence[str], optional: Iterable[str] = (),
                 droppable: Iterable[str] = ()) -> None:
        # a LeRobot dataset's episode (a LogSource with an episode) shows its roles' messages
        # on the topics the inputs name
        source = path if isinstance(path, LogSource) else None
        self.path, self.inputs = Path(source.path if source else path), dict(inputs)
        self.log = open_log(source or self.path, roles={r: t for t, r in self.inputs.items()})
        # several candidates: the first the log has messages on is the clock (the others are
        # then ordinary inputs, or absent optional ones)
        candidates = [clock_topic] if isinstance(clock_topic, str) else list(clock_topic)
        if len(candidates) > 1:   # a skill-label String is sampled, not a clock (see program.py)
            candidates = [t for t in candidates
                          if self.log.topics.get(t) != LABEL_STRING_TYPE] or candidates
        # none has messages: the first that is not optional is the clock the check names (with
        # auto a log without labels needs its joint states, not the labels it may lack)
        fallback = next((t for t in candidates if t not in set(optional)),
                        candidates[0] if candidates else None)
        # no candidate at all: a fixed-rate clock, whose steps are ticks, not a topic's
        clock_topic = next((t for t in candidates if self.log.counts.get(t)), fallback)
        self.clock_topic = clock_topic
        try:
            # an optional topic the log lacks is left out, unless it is the clock: then the
            # check names it, with --clock as its fix
            # droppable topics (programs' inputs) too, but only where the clock has messages:
            # a log without its clock fails naming every missing input, droppable or not
            may_lack = set(optional) | (set(droppable) if clock_topic is None
                                        or self.log.counts.get(clock_topic) else set())
            self.absent = sorted(t for t in may_lack if t in self.inputs
                                 and t != clock_topic and not self.log.counts.get(t))
            for topic in self.absent:
                del self.inputs[topic]
            check_inputs(self.log, self.inputs,
                         self.inputs.get(clock_topic) if clock_topic in set(optional) else None)
        except InputFileError:
            self.log.close()
            raise
        self.info = LogInfo(self.path, int(self.log.counts.get(clock_topic, 0)
                                           if clock_topic is not None else 0),
                            dict(self.log.metadata), self.log.demo_id)

    def messages(self) -> Iterator[tuple[str, int, Any]]:
        """(topic, ns since the log's start, decoded message) in time order, input topics only."""
        return self.log.messages(list(self.inputs))

    def close(self) -> None:
        self.log.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

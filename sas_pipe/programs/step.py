"""The online featurizer: programs fed one control step at a time, topics routed by role.

`StepFeaturizer` is what a fitted policy in the simulator uses (feed the step's messages with
`update(topic, msg)`, then read `features()`), and the offline featurizer is a loop over a log
that drives this same object, so both produce the same numbers for the same messages.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from sas_pipe.programs.program import ROLE_SEGMENT, Features, Program, Range


class StepFeaturizer:
    """A set of programs plus the role -> topic map that feeds them.

    Per control step: `update(topic, msg)` for each of its messages, `features()`, then
    `end_step()`. programs: program instances (from `select_programs`); topics: role -> topic.
    """

    def __init__(self, programs: Iterable[Program], topics: Mapping[str, str]) -> None:
        self.programs = list(programs)
        self.topics = dict(topics)
        self._routes: dict[str, list[tuple[str, Program]]] = {}
        for p in self.programs:
            for role in p.roles:
                self._routes.setdefault(self.topics[role], []).append((role, p))
        self._segment_topic = self.topics[ROLE_SEGMENT]
        # the programs that do something at the end of a step (motor programs)
        self._ending = [p for p in self.programs if type(p).end_step is not Program.end_step]
        self._columns: dict[str, Range] = {}
        self._in_column_order = sorted(self.programs, key=lambda p: p.kind != "sensor")
        for p in self._in_column_order:
            self._columns.update(p.columns())
        # Each program's values in its columns' order, one program after the other, are the
        # row in columns() order, unless two programs share a column (the same program twice).
        self._concatenate = (sum(len(p.columns()) for p in self.programs) == len(self._columns))
        self.reset()

    @property
    def input_topics(self) -> dict[str, str]:
        """topic -> role of every topic this featurizer reads (the segment clock included)."""
        out = {self._segment_topic: ROLE_SEGMENT}
        for topic, routes in self._routes.items():
            out[topic] = routes[0][0]
        return out

    def feeds_programs(self, topic: str) -> bool:
        """Whether a program reads `topic` (the segment clock only sets this object's own
        segment and phase labels, unless a program reads it too)."""
        return topic in self._routes

    def columns(self) -> dict[str, Range]:
        """Every feature column with its declared range, sensors then motors, program order."""
        return dict(self._columns)

    def reset(self) -> None:
        for p in self.programs:
            p.reset()
        self.segment_index: int | None = None
        self.segment: str | None = None
        self._visits = 0   # skills entered so far (String labels)
        self.phase: str | None = None
        self.phase_index: int | None = None

    def update(self, topic: str, msg: Any) -> None:
        """Feed one message; topics no program reads are ignored."""
        if topic == self._segment_topic:
            if hasattr(msg, "index"):   # sas_pipe_msgs/Segment
                self.segment_index, self.segment = int(msg.index), str(msg.name)
                # the demonstrator's controller phase: absent from logs recorded before it was
                # logged, and empty where no controller of the demonstrator ran (a rollout)
                phase = getattr(msg, "phase", "")
                self.phase = str(phase) if phase else None
                self.phase_index = int(msg.phase_index) if phase else None
            else:
                self._label(str(msg.data))
        for role, p in self._routes.get(topic, ()):
            p.update(role, msg)

    def _label(self, name: str) -> None:
        """A std_msgs/String skill label: the skill in force until the next label (empty: none);
        segment_index counts the visits, 0 for the first skill, +1 whenever the name changes
        (as the Segment topic's index does for skills run once each, in order)."""
        if not name:
            self.segment = self.segment_index = None
        elif name != self.segment:
            self.segment, self._visits = name, self._visits + 1
            self.segment_index = self._visits - 1

    def features(self) -> Features:
        """The current step's features, every column of `columns()` (None: no reading)."""
        return dict(zip(self._columns, self.feature_values()))

    def feature_values(self) -> list[float | None]:
        """The current step's features as a list in `columns()` order (featurize's rows)."""
        if self._concatenate:
            row: list[float | None] = []
            for p in self._in_column_order:
                row += p.feature_values()
            return row
        out: Features = {}
        for p in self.programs:
            out.update(p.features())
        return [out[c] for c in self._columns]

    def end_step(self) -> None:
        """Close the control step whose features were just taken: the commands sent in it
        become the motor programs' levels in force (m) for the next step. Offline, after each
        row; online, after the step's command messages have been fed."""
        for p in self._ending:
            p.end_step()

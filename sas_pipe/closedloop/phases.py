"""The demonstrator's phases in a log (`--segments phases`): the control steps each ran, from
the skill-label topic's phase field (one message per control step), and where a skill of the
phase level starts in the log (`skill_start`: a rollout of it starts there)."""

from __future__ import annotations

import functools
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from sas_pipe.closedloop.startstate import DemoLog
from sas_pipe.errors import InputFileError
from sas_pipe.logs import open_log
from sas_pipe.model.phases import segment_of
from sas_pipe.programs.program import ROLE_SEGMENT


def phase_step_sets(log: DemoLog) -> dict[str, list[int]]:
    """phase name -> the control steps it ran in the log (all its visits), ascending;
    InputFileError when the log carries no phase labels (recorded before them, or another
    robot's). Read once per log and worker: evaluate's tasks of one log run back to back,
    each skill's asking for its start (as `evaluate.tasks.load_start_log` caches the log)."""
    sets = _phase_step_sets(str(log.path), log.robot.topics[ROLE_SEGMENT],
                            float(log.record_config().control_rate_hz))
    return {k: list(v) for k, v in sets.items()}


@functools.lru_cache(maxsize=4)
def _phase_step_sets(path: str, topic: str, rate: float) -> dict[str, tuple[int, ...]]:
    steps: dict[str, set[int]] = defaultdict(set)
    log_path = Path(path)
    try:
        with open_log(log_path) as f:
            for _, t_ns, msg in f.messages([topic]):
                phase = getattr(msg, "phase", "")
                if phase:
                    steps[str(phase)].add(round(t_ns * rate / 1e9))
    except OSError as exc:
        raise InputFileError(log_path, f"cannot read the log ({exc.strerror or exc})") from None
    if not steps:
        raise InputFileError(log_path, "carries no phase labels: it cannot start a chain of "
                             "phases (record it again, or use --segments recorded)")
    return {k: tuple(sorted(v)) for k, v in steps.items()}


def phase_steps(log: DemoLog) -> dict[str, int]:
    """phase name -> how many control steps it ran in the log (all its visits)."""
    return {k: len(v) for k, v in phase_step_sets(log).items()}


@dataclass(frozen=True)
class SkillStart:
    """Where a skill of the phase level (a run of one segment's phases) starts in one log.

    segment: the recorded segment it is part of (whose saved state a rollout restores);
    first_step: its first step (its first visit's); last_step: the last step of that visit
    (the demonstration a rollout is measured against); n_steps: the steps all its phases ran,
    every visit (its horizon's base, as the chain's)."""

    segment: str
    first_step: int
    last_step: int
    n_steps: int


def skill_start(log: DemoLog, phases: Sequence[str]) -> SkillStart:
    """The skill made of `phases` in `log`; InputFileError (one line) when the log ran none of
    them or runs them outside their segment."""
    per_phase = phase_step_sets(log)
    steps = sorted(s for p in phases for s in per_phase.get(p, ()))
    segment = segment_of(phases[0])
    if not steps:
        raise InputFileError(log.path, f"ran none of the phases {', '.join(phases)}")
    span = log.spans.get(segment)
    if span is None or not span.first_step <= steps[0] <= span.last_step:
        raise InputFileError(log.path, f"runs phase {phases[0]!r} outside its segment "
                             f"{segment!r}")
    last = steps[0]
    for s in steps[1:]:          # the first visit: consecutive steps from the first
        if s != last + 1:
            break
        last = s
    return SkillStart(segment, steps[0], min(last, span.last_step), len(steps))

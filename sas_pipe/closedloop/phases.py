"""The demonstrator's phases in a log (`--segments phases`): how many control steps each ran,
from the skill-label topic's phase field (one message per control step)."""

from __future__ import annotations

from collections import defaultdict

from sas_pipe.closedloop.startstate import DemoLog
from sas_pipe.errors import InputFileError
from sas_pipe.logs import open_log
from sas_pipe.programs.program import ROLE_SEGMENT


def phase_steps(log: DemoLog) -> dict[str, int]:
    """phase name -> the control steps it ran in the log (all its visits); InputFileError when
    the log carries no phase labels (recorded before them, or another robot's)."""
    topic = log.robot.topics[ROLE_SEGMENT]
    rate = log.record_config().control_rate_hz
    steps: dict[str, set[int]] = defaultdict(set)
    try:
        with open_log(log.path) as f:
            for _, t_ns, msg in f.messages([topic]):
                phase = getattr(msg, "phase", "")
                if phase:
                    steps[str(phase)].add(round(t_ns * rate / 1e9))
    except OSError as exc:
        raise InputFileError(log.path, f"cannot read the log ({exc.strerror or exc})") from None
    if not steps:
        raise InputFileError(log.path, "carries no phase labels: it cannot start a chain of "
                             "phases (record it again, or use --segments recorded)")
    return {k: len(v) for k, v in steps.items()}

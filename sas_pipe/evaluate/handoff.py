"""evaluate --handoff's no-policy control: the next segment's controller run from a segment's
own saved start state (`closedloop/handoff.py`), one item per (start, segment), stored with a
key like a rollout's, so a rerun reuses it."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from sas_pipe import __version__
from sas_pipe.closedloop.handoff import handoff_control
from sas_pipe.closedloop.startstate import read_demo_log
from sas_pipe.digests import cached_file_digest
from sas_pipe.evaluate.tasks import PARTS_DIR, code_digest, stored_part
from sas_pipe.fsutil import write_json_atomic

CONTROL_NAME = "handoff_control"


@dataclass(frozen=True)
class ControlTask:
    log: str
    segment: str
    out_dir: str


def control_key(task: ControlTask) -> str:
    """The code (the rollouts' digest: it covers closedloop/handoff.py), the log's content
    and the segment."""
    log = Path(task.log)
    h = hashlib.sha256()
    for part in (__version__, code_digest(), str(log.resolve()), cached_file_digest(log),
                 task.segment, CONTROL_NAME):
        h.update(repr(part).encode())
    return h.hexdigest()


def run_control(task: ControlTask) -> bool | None:
    """Whether the next segment's controller reaches its goal from the segment's start (None:
    the last segment); stored in RUN/evaluate/parts/<demo>/<segment>__handoff_control.json."""
    part = (Path(task.out_dir) / PARTS_DIR / Path(task.log).stem
            / f"{task.segment}__{CONTROL_NAME}.json")
    key = control_key(task)
    stored = stored_part(part, key)
    if stored is not None:
        return stored["reached"]
    reached = handoff_control(read_demo_log(task.log), task.segment)
    write_json_atomic(part, {"key": key, "reached": reached})
    return reached

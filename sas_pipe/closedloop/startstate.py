"""A demonstration log's segment start states, and restoring one into a fresh simulation.

The recorder attaches, at the first step of every segment, `state/<segment>.bullet` (PyBullet
`saveBullet`) and `state/<segment>.json` (latch, noise generator, demonstrator). Restoring is the
robot's (`Robot.restore`, the robot the log's metadata names): build the seed's world again
exactly as the recorder did (same bodies in the same order, so the saved state fits), then put
the simulator, the latch and the noise generator back. The demonstrator's own controller state is not
restored: a rollout replaces the demonstrator by a fitted policy (or, in the replay, by the logged
commands).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from sas_pipe.constants import METADATA_NAME
from sas_pipe.errors import InputFileError
from sas_pipe.logs import open_log
from sas_pipe.logs.integrity import attachment_damage, storage_mcaps
from sas_pipe.robot.interface import Episode, Robot
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOT_KEY, ROBOTS


@dataclass(frozen=True)
class SegmentSpan:
    name: str
    first_step: int
    last_step: int

    @property
    def n_steps(self) -> int:
        return self.last_step - self.first_step + 1


@dataclass
class DemoLog:
    """What evaluate needs from one log's metadata and attachments (no messages read).

    states: segment name -> (bullet bytes, snapshot dict) for every segment with a saved state.
    """

    path: Path
    demo_id: str
    seed: int
    config_json: str
    layout: dict
    success: bool
    spans: dict[str, SegmentSpan]
    states: dict[str, tuple[bytes, dict]] = field(repr=False, default_factory=dict)
    damaged: list[str] = field(default_factory=list)   # attachments failing their CRC
    robot_name: str = DEFAULT_ROBOT   # the metadata's robot (none: a log from before it)

    @property
    def robot(self) -> Robot:
        return ROBOTS[self.robot_name]

    def record_config(self):
        """The robot's config the log was recorded with."""
        return self.robot.config(self.config_json)


def read_demo_log(path: str | os.PathLike[str]) -> DemoLog:
    """Metadata and segment start states of a recorded log; InputFileError if it lacks them."""
    path = Path(path)
    with open_log(path) as log:
        meta = log.metadata or None
        blobs = log.attachments("state/")
    if meta is None:
        raise InputFileError(path, f"no {METADATA_NAME!r} metadata record: not a sas-pipe log")
    # Checked before PyBullet sees them: a damaged .bullet crashed the interpreter (signal 11).
    damaged = [n for f in storage_mcaps(path) for n in attachment_damage(f)
               if n.startswith("state/")]
    robot_name = meta.get(ROBOT_KEY) or DEFAULT_ROBOT
    if robot_name not in ROBOTS:
        known = ROBOTS.names()
        raise InputFileError(path, f"recorded by robot {robot_name!r}, which is not registered "
                             f"(registered: {', '.join(known)})")
    try:
        spans = {name: SegmentSpan(name, int(a), int(b))
                 for name, a, b in json.loads(meta["segments"])}
        states: dict[str, tuple[bytes, dict]] = {}
        for name in spans:
            bullet, snap = blobs.get(f"state/{name}.bullet"), blobs.get(f"state/{name}.json")
            if bullet is not None and snap is not None and not {
                    f"state/{name}.bullet", f"state/{name}.json"} & set(damaged):
                states[name] = (bytes(bullet), json.loads(snap))
        return DemoLog(path, meta.get("demo_id") or path.stem, int(meta["seed"]),
                       meta["config"], json.loads(meta["layout"]),
                       meta.get("success") == "true", spans, states, damaged, robot_name)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputFileError(path, f"its {METADATA_NAME} metadata or saved states do not read "
                             f"({type(exc).__name__}: {exc}); record it again") from None


def restore_segment_start(log: DemoLog, segment: str) -> Episode:
    """A new `Episode` of the log's seed, its simulation at the segment's first step (the
    log's robot's `restore`; the demonstrator's controller state is left out, a
    rollout replaces it). The caller closes the Episode; `step_count` is the segment's first
    step."""
    for part in (f"state/{segment}.bullet", f"state/{segment}.json"):
        if part in log.damaged:
            raise InputFileError(log.path, f"attachment {part} fails its CRC check (the start "
                                 f"state of {segment!r} is damaged); record it again")
    if segment not in log.states:
        have = ", ".join(log.states) or "none"
        raise InputFileError(log.path, f"no saved start state for segment {segment!r} (saved: "
                             f"{have}); record with save_segment_states=true")
    bullet, snap = log.states[segment]
    return log.robot.restore(log.path, log.seed, log.record_config(), log.layout, segment,
                             bullet, snap)

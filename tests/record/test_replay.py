"""A segment replays from the simulator and demonstrator state stored at its start."""

from __future__ import annotations

import json

import pytest

from sas_pipe.record.config import RecordConfig
from sas_pipe.robot.spangle.episode import Episode

from .conftest import DecodedLog


@pytest.mark.parametrize("segment", ["turn", "push"])
def test_replay_from_segment_start(full_log: DecodedLog, tmp_path, segment):
    bullet = tmp_path / f"{segment}.bullet"
    bullet.write_bytes(full_log.attachments[f"state/{segment}.bullet"].data)
    snapshot = json.loads(full_log.attachments[f"state/{segment}.json"].data)
    first = {s[0]: s for s in full_log.segments}[segment][1]
    assert snapshot["step"] == first
    # cameras do not change the physics; leave them off for speed
    ep = Episode(int(full_log.meta["seed"]), RecordConfig(cameras=False))
    try:
        ep.restore(bullet, snapshot)
        assert ep.demo.segment == snapshot["demonstrator"]["segment"]
        assert ep.run()
        spans = ep.demo.segment_spans(ep.last_step)
        assert [s[0] for s in spans] == [s[0] for s in full_log.segments]
        assert abs(ep.step_count - int(full_log.meta["steps"])) <= 20
    finally:
        ep.close()

"""A rollout runs OpenCV on its own thread only (as featurize runs the programs), at every
step, and gives OpenCV's thread count back as it found it, also when the rollout fails."""

from __future__ import annotations

import cv2
import polars as pl
import pytest

from sas_pipe.artifacts.selection import load_fits, load_selection
from sas_pipe.closedloop.demotrack import read_track
from sas_pipe.closedloop.rollout import rollout
from sas_pipe.closedloop.startstate import read_demo_log


@pytest.fixture(scope="module")
def chosen(selected_run):
    """(DemoLog, DemoTrack, segment, Fit): the shortest segment's chosen space of the suite's
    selected run, from its fitted demonstration."""
    log = read_demo_log(selected_run / "logs" / "demo-000000.mcap")
    track = read_track(log.path, log.record_config().control_rate_hz,
                       max(s.last_step for s in log.spans.values()) + 1, log.robot)
    sel = load_selection(selected_run).filter(pl.col("selected"))
    segment = min(sel["segment"].to_list(), key=lambda s: log.spans[s].n_steps)
    name = sel.filter(pl.col("segment") == segment)["abstraction"][0]
    return log, track, segment, load_fits(selected_run)[(segment, name)]


def test_a_rollout_runs_opencv_single_threaded_and_restores_it(chosen):
    log, track, segment, fit = chosen
    before = cv2.getNumThreads()
    cv2.setNumThreads(2)
    try:
        seen: list[int] = []
        res = rollout(log, track, segment, fit, horizon_factor=0.2,
                      observer=lambda i, ep: seen.append(cv2.getNumThreads()))
        assert len(seen) == len(res.base_xyz) and set(seen) == {1}
        assert cv2.getNumThreads() == 2

        def fail(i, ep):
            if i == 1:
                raise RuntimeError("stop")
        with pytest.raises(RuntimeError, match="stop"):
            rollout(log, track, segment, fit, horizon_factor=0.2, observer=fail)
        assert cv2.getNumThreads() == 2
    finally:
        cv2.setNumThreads(before)

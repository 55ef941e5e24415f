"""Restoring a saved segment start state is exact: the demonstration's own commands, replayed
open loop from it, end in the state the demonstration ended the segment in."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.closedloop.rollout import replay_rollout
from sas_pipe.closedloop.startstate import restore_segment_start
from sas_pipe.errors import InputFileError
from sas_pipe.robot.spangle.goals import GoalTest


@pytest.mark.parametrize("segment", ["grasp", "turn", "reposition"])
def test_replay_of_logged_commands_reaches_the_logged_end_state(demo, segment):
    log, track = demo
    span = log.spans[segment]
    end = span.last_step + 1       # the next segment's first step: the state after the last
    goal = GoalTest(segment)
    ep = restore_segment_start(log, segment)
    try:
        assert not goal.reached(ep), f"{segment}: the goal already holds at the start"
    finally:
        ep.close()
    res = replay_rollout(log, track, segment, until_goal=False)
    np.testing.assert_allclose(res.base_xyz[-1], track.base_xyz[end], atol=1e-6)
    np.testing.assert_allclose(res.wrist_xyz[-1], track.wrist_xyz[end], atol=1e-6)
    assert len(res.base_xyz) == span.n_steps + 1
    assert res.residual == 0.0, f"{segment}: the demonstrator's goal does not hold after replay"


def test_restore_starts_where_the_log_says_and_idle_does_not_reach_the_goal(demo):
    log, track = demo
    span = log.spans["turn"]
    ep = restore_segment_start(log, "turn")
    try:
        np.testing.assert_allclose(ep.robot.base_pose()[0], track.base_xyz[span.first_step],
                                   atol=1e-9)
        assert ep.world.latched
        ep.robot.command_arm(np.zeros(4), 0.0)   # doing nothing must not turn the handle
        ep.physics(ep.cfg.substeps * span.n_steps)
        assert ep.world.latched
        assert not GoalTest("turn").reached(ep)
    finally:
        ep.close()


def test_a_log_without_saved_states_is_a_clear_error(demo):
    log, _ = demo
    stripped = type(log)(log.path, log.demo_id, log.seed, log.config_json, log.layout,
                         log.success, log.spans, {})
    with pytest.raises(InputFileError, match="no saved start state for segment 'push'"):
        restore_segment_start(stripped, "push")

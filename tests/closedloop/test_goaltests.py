"""Derived goal tests (closedloop/goaltests.py) on small exact data: the bands' known answers,
the floor, the events, the round trip through JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sas_pipe.closedloop.goaltests import DerivedGoal, GoalSpec, derive


class _Robot:
    """A stand-in: goal_state reads the quantities and events off the 'episode' (a dict)."""

    def __init__(self):
        self.goal_floors = {"reach": {"x": 0.5}}

    def goal_state(self, skill, ep):
        return ep["q"], ep["events"]


def _ends(values, events=True):
    return [{"reach": ({"x": x, "y": y}, events)} for x, y in values]


def test_bands_are_median_and_quantile_of_deviations_with_the_floor():
    ends = _ends([(0.0, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 4.0), (10.0, 5.0)])
    spec = derive(_Robot(), ends, ["reach", "other"], quantile=0.5)["reach"]
    x, y = spec.bands
    assert (x.name, y.name) == ("x", "y")
    # x: median 2, |dev| = 2 1 0 1 8 -> median 1; above the floor 0.5
    assert (x.centre, x.spread, x.tol, x.floor, x.lo, x.hi) == (2.0, 1.0, 1.0, 0.5, 0.0, 10.0)
    # y: median 3, |dev| = 2 1 0 1 2 -> 1; no floor
    assert (y.centre, y.spread, y.tol, y.floor) == (3.0, 1.0, 1.0, 0.0)
    assert (spec.n, spec.events_held) == (5, 5)


def test_the_floor_holds_when_the_demonstrations_agree_exactly():
    spec = derive(_Robot(), _ends([(1.0, 1.0)] * 4), ["reach"], quantile=0.95)["reach"]
    assert [(b.spread, b.tol) for b in spec.bands] == [(0.0, 0.5), (0.0, 0.0)]


def test_a_skill_without_quantities_keeps_its_events_alone():
    specs = derive(_Robot(), [{"last": ({}, True)}], ["last"], quantile=0.9)
    assert specs["last"].bands == () and specs["last"].n == 1
    goal = specs["last"].test(_Robot())
    assert isinstance(goal, DerivedGoal)
    assert goal.reached({"q": {}, "events": True})
    assert not goal.reached({"q": {}, "events": False})
    assert goal.residual({"q": {}, "events": False}) == 1.0


def test_a_skill_no_demonstration_ended_keeps_the_robots_own_test():
    """No end state (the last skill; logs without saved states): not its events alone, which
    for the approach would hold everywhere, but the robot's own test."""
    class Robot(_Robot):
        def goal(self, skill):
            return ("robot's own", skill)

    spec = derive(Robot(), [{}], ["reach"], 0.9)["reach"]
    assert spec.n == 0 and spec.test(Robot()) == ("robot's own", "reach")


def test_the_derived_goal_needs_every_band_and_the_events():
    spec = derive(_Robot(), _ends([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)]), ["reach"], 1.0)["reach"]
    goal = spec.test(_Robot())   # x: 1 +- 1 ; y: 0 +- 0
    assert goal.reached({"q": {"x": 2.0, "y": 0.0}, "events": True})
    assert not goal.reached({"q": {"x": 2.5, "y": 0.0}, "events": True})
    assert goal.residual({"q": {"x": 2.5, "y": 0.25}, "events": True}) == pytest.approx(0.75)
    assert not goal.reached({"q": {"x": 1.0, "y": 0.0}, "events": False})
    assert goal.residual({"q": {"x": 1.0, "y": 0.0}, "events": True}) == 0.0


def test_a_spec_round_trips_through_json():
    spec = derive(_Robot(), _ends([(0.1, 0.2), (0.3, 0.5)]), ["reach"], 0.9)["reach"]
    back = GoalSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
    assert back == spec and back.digest_part() == spec.digest_part()


@pytest.mark.parametrize("q", [0.0, -0.1, 1.5, np.nan])
def test_a_bad_quantile_is_rejected(q):
    with pytest.raises(ValueError, match="quantile"):
        derive(_Robot(), _ends([(0.0, 0.0)]), ["reach"], q)

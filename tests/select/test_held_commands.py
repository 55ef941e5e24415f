"""select's coverage rule: a motor program is ineligible in a segment where the demonstrations
move a command channel that the program leaves to the robot's hold (fitting/demo.held_but_moved;
the channels: MotorProgram.channels)."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from sas_pipe.fitting.demo import Moments, held_but_moved
from sas_pipe.programs.motors.base import HOLD_START, HOLD_ZERO

RANGES = {"m.x.v": (-2.0, 2.0), "m.x.g": (0.0, 0.1)}


def _moments(segment, **cols):
    return {(segment, c): Moments.of(np.asarray(v, float)) for c, v in cols.items()}


def test_a_velocity_held_at_zero_moves_by_its_activity_and_a_set_point_by_its_spread():
    undriven = (("m.x.v", HOLD_ZERO), ("m.x.g", HOLD_START))
    # a velocity of RMS 0.2 (0.1 of its largest magnitude, 2): moved; 0.02: not
    # a set-point constant at 0.08 (a gripper held open): not moved, however far from zero
    mom = {**_moments("s", **{"m.x.v": [0.2, -0.2] * 50, "m.x.g": [0.08] * 100})}
    assert held_but_moved(mom, "s", undriven, RANGES, 0.05) == ["m.x.v"]
    mom = _moments("s", **{"m.x.v": [0.02, -0.02] * 50, "m.x.g": [0.08] * 100})
    assert held_but_moved(mom, "s", undriven, RANGES, 0.05) == []
    # the set-point closing from 0.08 to 0.02 half-way: its standard deviation 0.03 is 0.3 of
    # its range (0.1): moved
    mom = _moments("s", **{"m.x.v": [0.0] * 100, "m.x.g": [0.08] * 50 + [0.02] * 50})
    assert held_but_moved(mom, "s", undriven, RANGES, 0.05) == ["m.x.g"]
    assert held_but_moved(mom, "s", undriven, RANGES, 0.35) == []
    # a segment without samples of a column, and another segment's samples, decide nothing
    assert held_but_moved(mom, "other", undriven, RANGES, 0.05) == []


def test_the_programs_say_which_channels_they_drive_and_the_plan_what_each_leaves():
    from sas_pipe.fitting.mapreduce import undriven_channels
    from sas_pipe.model.config import SelectConfig
    from sas_pipe.programs.library import load_library

    class A:   # the plan's view of an abstraction
        def __init__(self, motor, columns):
            self.motor, self.level_columns = motor, tuple(columns)

    arm = [f"m.arm.{v}" for v in ("q0", "q1", "q2", "wrist", "gripper")]
    grasped = [f"m.grasped_arm.{v}" for v in ("q0", "q1", "q2")]
    nav = ["m.navigation.speed", "m.navigation.turn"]
    plans = [A("navigation", nav), A("arm", arm), A("grasped_arm", grasped)]
    got = dict(undriven_channels(load_library(SelectConfig().abstractions), plans))
    # the program that holds the grasp leaves the wrist (held still) and the gripper (held
    # where it was) to the robot, and the base; the arm program leaves only the base
    assert got["grasped_arm"] == (("m.navigation.speed", HOLD_ZERO),
                                  ("m.navigation.turn", HOLD_ZERO),
                                  ("m.arm.wrist", HOLD_ZERO), ("m.arm.gripper", HOLD_START))
    assert got["arm"] == (("m.navigation.speed", HOLD_ZERO), ("m.navigation.turn", HOLD_ZERO))
    assert [c for c, _ in got["navigation"]] == arm
    # a channel no program in the plan shows a level of cannot be judged: it is left out
    got = dict(undriven_channels(load_library(SelectConfig().abstractions), plans[:1] + plans[2:]))
    assert got["grasped_arm"] == (("m.navigation.speed", HOLD_ZERO),
                                  ("m.navigation.turn", HOLD_ZERO))


def test_in_the_recorded_grasp_the_programs_that_hold_the_gripper_are_ineligible(selected_run):
    """On a real recording: the grasp closes the gripper, so every space of the program that
    holds it is out (flagged), though its arm joints are active; the arm's are in."""
    sel = pl.read_parquet(selected_run / "selection" / "selection.parquet")
    grasp = sel.filter(pl.col("segment") == "grasp")
    held = grasp.filter(pl.col("motor") == "grasped_arm")
    if held.height == 0:
        pytest.skip("the library has no grasped_arm space")
    assert not held["eligible"].any()
    assert all("holds_moved_command" in f for f in held["flags"].to_list())
    assert (held["motor_activity"] > 0.05).all()     # active: out for the held gripper alone
    arm = grasp.filter(pl.col("motor") == "arm")
    assert arm["eligible"].all()
    assert not any("holds_moved_command" in f for f in arm["flags"].to_list())

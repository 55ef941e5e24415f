"""The world's and the demonstrator's conditions (issue 10's "must show"), on the suite's two
recorded demonstrations (seeds 0 and 1). Was benchmarks/world_conditions.py.

The log holds neither the demonstrator's phase transitions nor contacts with the door (no
topic for them), so each seed is simulated again with the log's own config, cameras off (the
cameras change neither the physics nor the demonstrator, which reads the simulator's truth);
the re-simulation must repeat the log's segments step for step. About 4 s of CPU per seed.

What is checked, per demonstration:
- success, and every segment at least MIN_SEGMENT_STEPS control steps, none of them waiting
  for `min_segment_steps` (the demonstrator's goals are reached, not timed);
- every phase transition triggered by a sensed event (no timer exists to trigger one);
- traverse: the door left still (angle change <= 0.02 rad) and no robot-door contact point;
- the door shut until the push;
- reposition's end inside the reposition goal's tolerances (the fingertips ahead of, left of
  and at the height the push needs);
- push and traverse navigation-only: the arm's commanded joint velocities, RMS over the
  segment as a fraction of each joint's limit, at most NAVIGATION_ONLY_ARM_RMS (seed 0: push
  0.009, traverse 0.0015; reposition, for scale, 0.18);
- the handle too small to be a blob over at least the first 20 % of the approach (the
  featurizer's own `blob[handle]` program over the log's images; seed 0: 49 %).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.logs import open_log
from sas_pipe.programs.registry import SENSORS
from sas_pipe.programs.step import StepFeaturizer
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle import task
from sas_pipe.robot.spangle.config import SpangleConfig
from sas_pipe.robot.spangle.episode import Episode

pytestmark = pytest.mark.slow

MIN_SEGMENT_STEPS = 40
BLOB_NULL_PREFIX = 0.20          # the handle must be undetectable over this first fraction
NAVIGATION_ONLY_ARM_RMS = 0.05   # well below reposition's 0.18, above push's 0.009
SENSED_EVENTS = {"distance", "heading", "beam", "touch", "latch_released", "released",
                 "door_angle"}


class Probe:
    """Episode sink: per control step, the door angle, robot-door contacts and the arm's
    commanded velocities; the fingertips where reposition ended."""

    def __init__(self):
        self.rows: list[tuple[int, int, float, int]] = []
        self.arm: list[tuple[float, ...]] = []
        self.reposition_end = None

    def segment_start(self, ep, segment, step):
        if segment == SC.SEGMENTS.index("push"):   # the state reposition ended in
            forward, left, z = task.in_base_frame(ep.robot, task.fingertip_point(ep.robot))
            self.reposition_end = (float(forward), float(left - task.push_min_left(
                ep.world.layout)), float(z + task.BASE_HEIGHT_M))

    def control_step(self, ep, data):
        contacts = ep.p.getContactPoints(bodyA=ep.robot.body, bodyB=ep.world.door)
        self.rows.append((data.step, data.command.segment, ep.world.door_angle(), len(contacts)))
        self.arm.append((data.command.segment, *data.command.arm_rad_s))


def simulate(seed: int, cfg: SpangleConfig) -> dict:
    ep = Episode(seed, cfg.replace(cameras=False))
    probe = Probe()
    try:
        success = ep.run(probe)
        spans = [list(s) for s in ep.demo.segment_spans(ep.last_step)]
        transitions = [t.as_dict() for t in ep.demo.transitions]
        held = ep.demo.held_steps
    finally:
        ep.close()
    rows, arm = np.array(probe.rows, float), np.array(probe.arm, float)
    limits = np.array([SC.ARM_VELOCITY_LIMIT_RAD_S[j] for j in (*SC.ARM_JOINTS, SC.WRIST_JOINT)])
    arm_rms = {name: float((np.sqrt((arm[arm[:, 0] == k, 1:] ** 2).mean(axis=0)) / limits).max())
               for k, name in enumerate(SC.SEGMENTS) if (arm[:, 0] == k).any()}
    trav = rows[rows[:, 1] == SC.SEGMENTS.index("traverse")]
    push = rows[rows[:, 1] == SC.SEGMENTS.index("push")]
    return {"success": success, "spans": spans, "transitions": transitions, "held_steps": held,
            "traverse_door_change": float(np.ptp(trav[:, 2])),
            "traverse_contact_steps": int((trav[:, 3] > 0).sum()),
            "door_at_push_start": float(push[0, 2]),
            "reposition_end": probe.reposition_end, "arm_rms": arm_rms}


def handle_blob_null_prefix(path, approach: tuple[int, int]) -> float:
    """The fraction of the approach before the first control step with a handle blob (the
    features taken once all of a step's messages are in, as the feature table has them)."""
    fz = StepFeaturizer([SENSORS["blob"]("handle")], FeaturizeConfig().topics)
    first, last = approach
    seen: list[bool] = []
    current = None
    with open_log(path) as log:
        for topic, t_ns, msg in log.messages(list(fz.input_topics)):
            if current is not None and t_ns != current:
                seen.append(fz.features()["s.blob.handle.x"] is not None)
                if len(seen) > last:
                    break
            current = t_ns
            fz.update(topic, msg)
        else:
            seen.append(fz.features()["s.blob.handle.x"] is not None)
    seen = seen[first:last + 1]
    return next((i for i, s in enumerate(seen) if s), len(seen)) / len(seen)


@pytest.fixture(scope="module", params=["demo-000000", "demo-000001"])
def conditions(request, recorded_logs):
    path = recorded_logs / f"{request.param}.mcap"
    with open_log(path) as log:
        meta = dict(log.metadata)
    cfg = SpangleConfig(**json.loads(meta["config"]))
    spans = json.loads(meta["segments"])
    approach = next((a, b) for name, a, b in spans if name == "approach")
    return {"logged_success": meta["success"] == "true", "logged_spans": spans,
            "handle_null_prefix": handle_blob_null_prefix(path, approach),
            **simulate(int(meta["seed"]), cfg)}


def test_the_simulation_repeats_the_log_and_succeeds(conditions):
    assert conditions["logged_success"] and conditions["success"]
    assert conditions["spans"] == conditions["logged_spans"]


def test_every_segment_is_long_enough_without_waiting_for_the_minimum(conditions):
    lengths = {name: b - a + 1 for name, a, b in conditions["spans"]}
    assert list(lengths) == list(SC.SEGMENTS)
    assert min(lengths.values()) >= MIN_SEGMENT_STEPS, lengths
    assert conditions["held_steps"] == 0


def test_every_phase_transition_is_triggered_by_a_sensed_event(conditions):
    events = {t["event"] for t in conditions["transitions"]}
    assert events and events <= SENSED_EVENTS, events


def test_traverse_leaves_the_door_still_and_untouched(conditions):
    assert conditions["traverse_door_change"] <= 0.02
    assert conditions["traverse_contact_steps"] == 0
    assert abs(conditions["door_at_push_start"]) < 1e-3   # shut until the push


def test_reposition_ends_inside_the_reposition_goal(conditions):
    forward, left_past_min, height = conditions["reposition_end"]
    assert task.PUSH_READY_FORWARD_M[0] <= forward <= task.PUSH_READY_FORWARD_M[1]
    assert task.PUSH_READY_LEFT_M[0] <= left_past_min <= task.PUSH_READY_LEFT_M[1]
    assert abs(height - task.PUSH_HEIGHT_M) <= task.PUSH_READY_HEIGHT_TOL_M


def test_push_and_traverse_are_navigation_only(conditions):
    rms = conditions["arm_rms"]
    assert rms["push"] <= NAVIGATION_ONLY_ARM_RMS and rms["traverse"] <= NAVIGATION_ONLY_ARM_RMS
    assert rms["reposition"] > NAVIGATION_ONLY_ARM_RMS   # the threshold separates them


def test_the_handle_is_no_blob_over_the_start_of_the_approach(conditions):
    assert conditions["handle_null_prefix"] >= BLOB_NULL_PREFIX

"""The demonstrator's phase changes are triggered by sensed events, never by a timer: the
transitions stored with the log (the demonstrator state at the traverse segment's start) name an
event for every change, and the log's own sensor messages show that event at that step."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sas_pipe import constants as C
from sas_pipe.errors import ConfigError
from sas_pipe.record.config import RecordConfig
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle import task
from sas_pipe.robot.spangle.demonstrator import EVENTS

from .conftest import DecodedLog


def _transitions(full_log: DecodedLog) -> tuple[list[dict], dict]:
    state = json.loads(full_log.attachments["state/traverse.json"].data)["demonstrator"]
    return state["transitions"], state


def test_every_phase_change_names_a_sensed_event(full_log: DecodedLog):
    transitions, state = _transitions(full_log)
    assert transitions, "no transitions stored"
    assert {t["event"] for t in transitions} <= set(EVENTS)
    assert not any("time" in t["event"] or "settle" in t["event"] for t in transitions)
    # one segment end per segment before traverse, at the step before the next one starts
    spans = {name: (a, b) for name, a, b in full_log.segments}
    ends = [t for t in transitions if t["after"] == "end"]
    assert [t["segment"] for t in ends] == list(SC.SEGMENTS[:-1])
    for t in ends:
        assert t["step"] == spans[t["segment"]][1]
    # no reached goal waited for the 40-step minimum: every segment is long by itself
    assert state["held_steps"] == 0


def test_the_grasp_ends_on_the_handle_between_the_fingers(full_log: DecodedLog):
    """At the grasp's last step the log's contacts say beam broken, both pads touching, and the
    joint states say the fingers closed on something 2-3.3 cm wide."""
    transitions, _ = _transitions(full_log)
    end = next(t for t in transitions if t["segment"] == "grasp" and t["after"] == "end")
    _, con = full_log.messages[SC.TOPIC_CONTACTS][end["step"]]
    assert con.gripper_beam
    pads = [con.in_contact[SC.CONTACT_SENSORS.index(f"finger_{s}")] for s in ("left", "right")]
    assert all(pads)
    _, js = full_log.messages[SC.TOPIC_JOINT_STATES][end["step"]]
    opening = sum(js.position[js.name.index(f)] for f in SC.FINGER_JOINTS)
    assert task.GRASP_MIN_OPENING_M < opening < task.GRASP_CLOSED_M + 0.002   # encoder noise
    # and the close phase began once the beam broke at the hub
    close = next(t for t in transitions if t["segment"] == "grasp" and t["after"] == "close")
    assert close["event"] == "beam"
    assert full_log.messages[SC.TOPIC_CONTACTS][close["step"]][1].gripper_beam


def _handle_angle(full_log: DecodedLog, step: int) -> float:
    def rot(k):
        tf = {x.child_frame_id: x for x in full_log.messages[C.TOPIC_TF][k][1].transforms}
        q = tf[SC.FRAME_HANDLE].transform.rotation
        return Rotation.from_quat([q.x, q.y, q.z, q.w])
    return (rot(0).inv() * rot(step)).magnitude()


def test_the_turn_ends_when_the_latch_releases_not_before(full_log: DecodedLog):
    transitions, _ = _transitions(full_log)
    end = next(t for t in transitions if t["segment"] == "turn" and t["after"] == "end")
    assert end["event"] == "latch_released"
    # the handle is at the unlatch angle at the end, and was short of it a few steps before
    assert _handle_angle(full_log, end["step"] + 1) >= math.pi / 4 - 0.015
    assert _handle_angle(full_log, end["step"] - 5) < math.pi / 4 - 0.01


def test_the_push_opens_the_door_past_the_pass_angle_then_lets_go(full_log: DecodedLog):
    """The base drives until the door is RecordConfig.push_past_rad past the pass angle (the
    margin a fitted policy needs: docs/evaluate.md, "Why push fails"), then turns off it."""
    transitions, _ = _transitions(full_log)
    push = [t for t in transitions if t["segment"] == "push"]
    assert [(t["before"], t["after"], t["event"]) for t in push] == [
        ("push", "let_go", "door_angle"), ("let_go", "end", "distance")]
    end = push[0]
    layout = json.loads(full_log.meta["layout"])
    from sas_pipe.robot.spangle.world import WorldLayout

    past = json.loads(full_log.meta["config"])["push_past_rad"]
    assert past > 0.0       # the default: a margin
    need = task.pass_angle(WorldLayout(**layout)) + past

    def door(k):
        tf = {x.child_frame_id: x for x in full_log.messages[C.TOPIC_TF][k][1].transforms}
        q = tf[SC.FRAME_DOOR].transform.rotation
        return Rotation.from_quat([q.x, q.y, q.z, q.w])
    angles = [(door(0).inv() * door(k)).magnitude() for k in (end["step"] - 3, end["step"] + 1)]
    assert angles[0] < need <= angles[1] + 1e-3
    # and during traverse the door stays where the push left it
    last = len(full_log.messages[C.TOPIC_TF]) - 1
    final = (door(0).inv() * door(last)).magnitude()
    assert abs(final - angles[1]) <= 0.02
    assert np.isfinite(final)


def test_push_and_traverse_drive_the_base_only(full_log: DecodedLog):
    """The paper's push and traverse are navigation skills: while the base drives, the arm's
    PID holds its pose, so its commanded joint velocities stay near zero (RMS under 2% of each
    joint's limit), while in reposition they do not."""
    spans = {name: (a, b) for name, a, b in full_log.segments}
    arm = full_log.messages[SC.TOPIC_ARM_COMMAND]
    limits = np.array([SC.ARM_VELOCITY_LIMIT_RAD_S[j] for j in (*SC.ARM_JOINTS, SC.WRIST_JOINT)])

    def rms(segment):
        a, b = spans[segment]
        v = np.array([arm[k][1].velocity[:4] for k in range(a, b + 1)])
        return np.sqrt((v ** 2).mean(axis=0)) / limits

    for segment in ("push", "traverse"):
        assert rms(segment).max() < 0.02, (segment, rms(segment))
    assert rms("reposition").max() > 0.05


@pytest.mark.parametrize("past", [0.0, 0.02])
def test_push_past_rad_sets_where_the_demonstrator_lets_go(full_log: DecodedLog, tmp_path, past):
    """Replayed from the recorded push start with another push_past_rad, the let-go comes at
    the pass angle plus that margin (0: at the pass angle, the demonstrator before the
    option), within the door's travel in one control step; the demonstration still succeeds."""
    bullet = tmp_path / "push.bullet"
    bullet.write_bytes(full_log.attachments["state/push.bullet"].data)
    snapshot = json.loads(full_log.attachments["state/push.json"].data)
    from sas_pipe.robot.spangle.episode import Episode
    from sas_pipe.robot.spangle.world import WorldLayout

    ep = Episode(int(full_log.meta["seed"]), RecordConfig(cameras=False, push_past_rad=past))
    try:
        ep.restore(bullet, snapshot)
        let_go = []
        original = ep.demo._to

        def to(phase, event, detail=""):
            if phase == "let_go":
                let_go.append(ep.world.door_angle())
            original(phase, event, detail)

        ep.demo._to = to
        assert ep.run(), ep.demo.failure
    finally:
        ep.close()
    need = task.pass_angle(WorldLayout(**json.loads(full_log.meta["layout"]))) + past
    assert len(let_go) == 1
    assert need <= let_go[0] <= need + 0.01


@pytest.mark.parametrize("bad", [-0.01, 0.31, "0.03", True])
def test_a_bad_push_margin_is_refused(bad):
    with pytest.raises(ConfigError, match="push_past_rad"):
        RecordConfig(push_past_rad=bad)


def test_a_bad_push_margin_on_the_command_line_is_one_line_and_records_nothing(tmp_path):
    from click.testing import CliRunner

    from sas_pipe.cli import main

    run = tmp_path / "run"
    res = CliRunner().invoke(main, ["record", str(run), "--demos", "1",
                                    "--config", "push_past_rad=-1"])
    assert res.exit_code != 0
    assert "push_past_rad" in res.output and len(res.output.strip().splitlines()) == 1
    assert not (run / "logs").exists() or not any((run / "logs").iterdir())

"""The second robot: the Franka Panda pushing a puck to a marked target (sas_pipe/robot/panda).

One short demonstration is recorded through the record stage (the same bytes twice), its
skills follow the demonstrator's events, it featurizes with the robot's own topics and library
file (labels from a std_msgs/String, joints and commands as the log carries them), its goal
tests know the answer on exact states, and the closed loop's replay of its logged commands
from a saved skill start reaches that skill's goal."""

from __future__ import annotations

import itertools
import json
import shutil
from types import SimpleNamespace

import numpy as np
import polars as pl
import pytest

from sas_pipe.artifacts.run_robot import with_robot_library
from sas_pipe.closedloop.demotrack import read_track
from sas_pipe.closedloop.rollout import replay_rollout
from sas_pipe.closedloop.startstate import read_demo_log, restore_segment_start
from sas_pipe.data_files import data_path
from sas_pipe.featurize import FeaturizeConfig
from sas_pipe.featurize.stage import featurize
from sas_pipe.logs import open_log
from sas_pipe.model.config import SelectConfig
from sas_pipe.programs.library import load_library
from sas_pipe.record.stage import record
from sas_pipe.robot.interface import ROBOT_KEY
from sas_pipe.robot.panda import constants as K
from sas_pipe.robot.panda import task
from sas_pipe.robot.registry import ROBOTS
from sas_pipe.segment.config import SegmentConfig

SEED = 4
PANDA = ROBOTS["panda"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    run = tmp_path_factory.mktemp("panda") / "run"
    summary = record(run, robot="panda", demos=1, seed=SEED)
    assert summary.succeeded == 1
    return run


def log_of(run):
    return run / "logs" / f"demo-{SEED:06d}.mcap"


def test_a_recorded_demonstration_names_its_robot_and_performs_the_skills_in_order(run):
    with open_log(log_of(run)) as log:
        meta = log.metadata
        types = dict(log.topics)
        labels = [m.data for _, _, m in log.messages([K.TOPIC_SKILL])]
    assert meta[ROBOT_KEY] == "panda" and meta["success"] == "true"
    spans = json.loads(meta["segments"])
    assert [s[0] for s in spans] == list(K.SKILLS)
    assert spans[0][1] == 0 and all(a[2] + 1 == b[1] for a, b in itertools.pairwise(spans))
    assert spans[-1][2] + 1 == int(meta["steps"]) == len(labels)
    assert labels == [name for name, a, b in spans for _ in range(a, b + 1)]
    assert types == K.TOPIC_TYPES   # standard ROS 2 types only
    assert not any(t.startswith("sas_pipe_msgs/") for t in types.values())


def test_the_same_seed_records_the_same_bytes(run, tmp_path):
    again = tmp_path / "again"
    record(again, robot="panda", demos=1, seed=SEED)
    assert log_of(again).read_bytes() == log_of(run).read_bytes()


def test_it_featurizes_with_its_topics_and_library(run):
    featurize(run, FeaturizeConfig(topics=dict(PANDA.topics),
                                   abstractions=data_path(PANDA.library)))
    table = pl.read_parquet(run / "features" / f"demo-{SEED:06d}.parquet")
    with open_log(log_of(run)) as log:
        spans = json.loads(log.metadata["segments"])
        joints = [m for _, _, m in log.messages([K.TOPIC_JOINT_STATES])]
        commands = [m for _, _, m in log.messages([K.TOPIC_ARM_COMMAND])]
    assert table["segment"].to_list() == [n for n, a, b in spans for _ in range(a, b + 1)]
    q = np.array([[j.position[list(j.name).index(n)] for n in K.DRIVEN_JOINTS] for j in joints])
    got = table.select([f"s.grasped_arm.q{i}" for i in range(3)]).to_numpy()
    np.testing.assert_allclose(got, q, rtol=0, atol=1e-12)
    qd = np.array([list(c.velocity) for c in commands])
    levels = table.select(["m.arm.q0", "m.arm.q1", "m.arm.q3"]).to_numpy()
    np.testing.assert_allclose(levels[1:], qd[:-1], rtol=0, atol=1e-12)   # m: the last sent
    assert table["s.blob.target.x"].null_count() < table.height   # the camera sees the marker


def test_bare_featurize_and_select_take_the_runs_robots_topics_and_library(run, tmp_path):
    # the same log in a second run: featurize with no topics or library given reads the Panda's
    # (from the record manifest's robot) and writes the table the explicit config writes
    explicit = tmp_path / "explicit"
    shutil.copytree(run, explicit)
    featurize(explicit, FeaturizeConfig(topics=dict(PANDA.topics),
                                        abstractions=data_path(PANDA.library)))
    bare = tmp_path / "bare"
    shutil.copytree(run, bare, ignore=shutil.ignore_patterns("features"))
    featurize(bare)
    name = f"features/demo-{SEED:06d}.parquet"
    assert pl.read_parquet(bare / name).equals(pl.read_parquet(explicit / name))
    # select's and segment's configs take its library the same way; the default robot's stay
    assert with_robot_library(SelectConfig(), bare).abstractions == data_path(PANDA.library)
    assert with_robot_library(SegmentConfig(), bare).abstractions == data_path(PANDA.library)
    assert with_robot_library(SelectConfig(), tmp_path / "none").abstractions is None
    given = SelectConfig(abstractions=data_path("abstractions.toml"))
    assert with_robot_library(given, bare) is given


def test_the_library_file_agrees_with_the_simulated_arm():
    lib = load_library(data_path(PANDA.library))
    sensors, motors = lib.parameters["sensor"], lib.parameters["motor"]
    assert tuple(sensors["arm"]["joints"]) == K.ARM_JOINTS
    assert [tuple(r) for r in sensors["arm"]["ranges_rad"]] == list(K.ARM_LIMITS_RAD)
    assert tuple(sensors["grasped_arm"]["joints"]) == tuple(motors["arm"]["joints"]) == (
        K.DRIVEN_JOINTS)
    assert motors["arm"]["velocity_limits_rad_s"] == [K.DRIVEN_VELOCITY_LIMIT_RAD_S] * 3
    colours = sensors["blob"]["colours_rgb"]
    assert {k: tuple(v) for k, v in colours.items()} == {
        "hand": K.HAND_RGB, "puck": K.PUCK_RGB, "target": K.TARGET_RGB,
        "distractor": K.DISTRACTOR_RGB}
    assert {a.motor for a in lib.abstractions} == {"arm"}


def state(hand, puck, target):
    return SimpleNamespace(hand=lambda: np.array(hand, float),
                           puck_xy=lambda: np.array(puck, float),
                           target_xy=lambda: np.array(target, float))


def test_the_goal_tests_know_the_answer():
    puck, target = (0.5, 0.0), (0.5, 0.2)      # push along +y: ready point behind, at -y
    ready = (0.5, -task.PUSH_BACKOFF_M, task.PUSH_HEIGHT_M)
    reach, push, retreat = (PANDA.goal(s) for s in K.SKILLS)
    assert reach.reached(state(ready, puck, target)) and reach.residual(
        state(ready, puck, target)) == 0.0
    off = (0.5 + task.REACH_TOL_M + 0.01, ready[1], ready[2])
    assert not reach.reached(state(off, puck, target))
    assert reach.residual(state(off, puck, target)) == pytest.approx(0.01)
    assert push.reached(state(ready, (0.5, 0.19), target))
    assert push.residual(state(ready, (0.5, 0.15), target)) == pytest.approx(
        0.05 - task.PUSH_TOL_M)
    up = (0.5, 0.1, task.RETREAT_HEIGHT_M + 0.01)
    assert retreat.reached(state(up, (0.5, 0.19), target))
    assert retreat.residual(state((0.5, 0.1, 0.15), (0.5, 0.19), target)) == pytest.approx(
        task.RETREAT_HEIGHT_M - 0.15)
    assert not retreat.reached(state(up, (0.5, 0.1), target))   # the puck knocked off
    with pytest.raises(ValueError, match="unknown skill 'open'"):
        PANDA.goal("open")


def test_the_logged_commands_replayed_from_a_saved_start_reach_the_goal(run):
    log = read_demo_log(log_of(run))
    span = log.spans["push"]
    with open_log(log_of(run)) as opened:
        steps = int(opened.metadata["steps"])
    track = read_track(log.path, log.record_config().control_rate_hz, steps, PANDA)
    res = replay_rollout(log, track, "push")
    assert res.success and res.steps == span.n_steps


def test_report_reads_its_camera_labels_and_frames(run):
    from sas_pipe.report.demo_log import read_demo_log_file

    demo = read_demo_log_file(log_of(run))
    with open_log(log_of(run)) as log:
        spans = json.loads(log.metadata["segments"])
        n_frames = log.counts[K.TOPIC_CAMERA_IMAGE]
    assert list(demo.cameras) == ["overhead"] and len(demo.cameras["overhead"].images) == n_frames
    cam = demo.cameras["overhead"]
    assert cam.frame_id == K.FRAME_CAMERA and (cam.width_px, cam.height_px) == (
        K.CAMERA_WIDTH_PX, K.CAMERA_HEIGHT_PX)
    changes = demo.segments.changes()
    assert changes.names == list(K.SKILLS) and changes.index.tolist() == [0, 1, 2]
    assert demo.skills == K.SKILLS and demo.base_frame == K.FRAME_BASE
    assert {K.FRAME_HAND, K.FRAME_PUCK, K.FRAME_TARGET} <= set(demo.poses)
    assert len(demo.poses[K.FRAME_HAND].t_s) == spans[-1][2] + 1


def test_a_saved_state_restores_and_the_demonstrators_controller_reaches_the_goal(run):
    log = read_demo_log(log_of(run))
    ep = restore_segment_start(log, "push")
    try:
        bullet, snapshot = PANDA.save_state(ep, ep.step_count)
        again = PANDA.restore_state(log.seed, ep.cfg, bullet, snapshot)
    finally:
        ep.close()
    fresh = PANDA.restore(log.path, log.seed, log.record_config(), log.layout, "push",
                          *log.states["push"])
    try:
        assert np.array_equal(again.hand(), fresh.hand())
        reached, steps = PANDA.controller_reaches(again, "push", again.step_count)
        assert reached and 0 < steps <= log.spans["push"].n_steps * 2
    finally:
        again.close()
        fresh.close()

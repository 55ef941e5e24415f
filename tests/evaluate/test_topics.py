"""evaluate runs a policy on the topics its feature tables were made from (featurize's topic
config, recorded in every table): a fit of the right camera's blobs sees the right camera."""

from __future__ import annotations

import json
import shutil

import polars as pl
import pytest

from sas_pipe.artifacts.feature_table import write_table
from sas_pipe.closedloop.online import OnlineFeatures, prime
from sas_pipe.closedloop.rollout import sensor_featurizer
from sas_pipe.closedloop.startstate import restore_segment_start
from sas_pipe.errors import ConfigError, RunDirError
from sas_pipe.evaluate import stage, tasks
from sas_pipe.evaluate.config import EvaluateConfig
from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.featurize.stage import featurize
from sas_pipe.model.config import SelectConfig
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.select.stage import select

from .conftest import DEMO, HELDOUT, policy_segment
from .test_online import _same

RIGHT = {"camera": SC.TOPIC_CAMERA_RIGHT_IMAGE}
BLOB = ["s.blob.door.x", "s.blob.door.y", "s.blob.door.w", "s.blob.door.h",
        "s.blob.handle.x", "s.blob.handle.y"]


@pytest.fixture(scope="module")
def right_run(run_dir, tmp_path_factory):
    """The suite's tiny run, featurized on the right camera and selected again."""
    run = tmp_path_factory.mktemp("topics") / "run"
    (run / "logs").mkdir(parents=True)
    (run / "evaluate" / "logs").mkdir(parents=True)
    shutil.copy(run_dir / "logs" / f"{DEMO}.mcap", run / "logs")
    shutil.copy(run_dir / "evaluate" / "logs" / f"{HELDOUT}.mcap", run / "evaluate" / "logs")
    featurize(run, FeaturizeConfig(topics=RIGHT))
    select(run, SelectConfig(trends=False))
    return run


def test_the_fit_topics_are_the_tables_topics(run_dir, right_run):
    assert stage.fit_topics(run_dir) == dict(FeaturizeConfig().topics)
    got = stage.fit_topics(right_run)
    assert got["camera"] == SC.TOPIC_CAMERA_RIGHT_IMAGE
    assert got == dict(FeaturizeConfig(topics=RIGHT).topics)


def test_online_features_read_the_configured_camera(run_dir, right_run, demo):
    """At segment starts, the right-camera featurizer online gives the right-camera table's
    row, which is not the left camera's (so the test would see the wrong camera)."""
    log, _ = demo
    right = pl.read_parquet(right_run / "features" / f"{DEMO}.parquet")
    left = pl.read_parquet(run_dir / "features" / f"{DEMO}.parquet")
    topics = FeaturizeConfig(topics=RIGHT).topics
    differ = 0
    for segment in ("approach", "grasp"):
        step = log.spans[segment].first_step
        ep = restore_segment_start(log, segment)
        try:
            fz = sensor_featurizer(BLOB, topics, motor="navigation")
            online = OnlineFeatures(ep, fz, log.demo_id, robot=log.robot)
            assert online.sides == ("right",)
            prime(fz, log.path, round(step / ep.cfg.control_rate_hz * 1e9))
            _, phi = online.step(step)
        finally:
            ep.close()
        r = right.filter(pl.col("step") == step).row(0, named=True)
        l_row = left.filter(pl.col("step") == step).row(0, named=True)
        for c in BLOB:
            assert _same(phi[c], r[c]), (segment, c, phi[c], r[c])
            differ += r[c] is not None and l_row[c] is not None and abs(r[c] - l_row[c]) > 1e-3
    assert differ > 0


def test_a_topic_the_simulator_does_not_publish_is_a_one_line_error(demo):
    log, _ = demo
    ep = restore_segment_start(log, "turn")
    try:
        fz = sensor_featurizer(BLOB, FeaturizeConfig(topics={"camera": "/other/image"}).topics)
        with pytest.raises(ConfigError, match="featurize.topics.camera='/other/image'"):
            OnlineFeatures(ep, fz, log.demo_id, robot=log.robot)
    finally:
        ep.close()


def test_evaluate_runs_the_rollouts_on_the_tables_topics(right_run, monkeypatch):
    seen = []
    real = tasks.rollout

    def spy(*args, **kwargs):    # what the rollouts are given (the engine runs in-process)
        seen.append(kwargs["topics"])
        return real(*args, **kwargs)

    monkeypatch.setattr(tasks, "rollout", spy)
    segment = policy_segment(right_run)
    stage.evaluate(right_run, EvaluateConfig(heldout_demos=1, horizon_factor=0.2,
                                             spaces=("chosen",), replay=False),
                   segments=[segment])
    assert seen and all(t == stage.fit_topics(right_run) for t in seen)
    assert seen[0]["camera"] == SC.TOPIC_CAMERA_RIGHT_IMAGE


def test_tables_featurized_with_different_topics_are_refused(tmp_path):
    frame = pl.DataFrame({"demo_id": ["d"], "step": [0], "t": [0.0], "segment": ["approach"],
                          "segment_index": [0]})
    (tmp_path / "features").mkdir()
    for name, topics in (("a", dict(FeaturizeConfig().topics)),
                         ("b", dict(FeaturizeConfig(topics=RIGHT).topics))):
        write_table(frame, tmp_path / "features" / f"{name}.parquet", {}, {"topics": topics})
    (tmp_path / "selection").mkdir()
    (tmp_path / "selection" / "selection.json").write_text(
        json.dumps({"chosen": {}, "files": ["a.parquet", "b.parquet"]}))
    with pytest.raises(RunDirError, match=r"a.parquet and b.parquet differ in camera"):
        stage.fit_topics(tmp_path)

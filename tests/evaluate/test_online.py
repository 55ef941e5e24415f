"""The online feature path (simulator -> recorder's messages -> StepFeaturizer) gives what
featurize computes offline from the same messages."""

from __future__ import annotations

import numpy as np
import polars as pl

from sas_pipe.closedloop.online import OnlineFeatures, prime
from sas_pipe.closedloop.rollout import rollout, sensor_featurizer
from sas_pipe.closedloop.startstate import restore_segment_start
from sas_pipe.featurize.stage import featurize_stream

from .conftest import policy_fit

SENSORS = ["s.blob.handle.x", "s.blob.handle.y", "s.blob.handle.w", "s.blob.handle.h",
           "s.blob.door.x", "s.sonar_hole.dist_center", "s.sonar_hole.angle_left",
           "s.sonar_object.angle_center", "s.arm.q0", "s.arm.q3", "s.grasped_arm.q1"]
LEVELS = {"navigation": ["m.navigation.speed", "m.navigation.turn"],
          "arm": ["m.arm.q0", "m.arm.q1", "m.arm.q2", "m.arm.wrist", "m.arm.gripper"]}


def _same(a, b) -> bool:
    return (a is None and b is None) or (a is not None and b is not None
                                         and abs(a - b) <= 1e-12 * max(1.0, abs(b)))


def test_online_features_at_a_segment_start_equal_the_feature_table(run_dir, demo):
    """The restored state, noise generator included, observed online, gives the recorded
    step's messages, hence featurize's row for that step; the log's prefix replayed (`prime`)
    gives the programs' history: the motor program's level in force, the sonar hole's track."""
    log, _ = demo
    table = pl.read_parquet(run_dir / "features" / f"{log.demo_id}.parquet")
    for segment, motor in (("grasp", "arm"), ("push", "navigation")):
        step = log.spans[segment].first_step
        ep = restore_segment_start(log, segment)
        try:
            fz = sensor_featurizer(SENSORS, motor=motor)
            online = OnlineFeatures(ep, fz, log.demo_id, robot=log.robot)
            assert online.needs_camera
            # the recorder's cameras run at half the control rate: the last frame before the
            # segment's start is what featurize holds at an odd first step
            prime(fz, log.path, round(step / ep.cfg.control_rate_hz * 1e9))
            _, phi = online.step(step)
        finally:
            ep.close()
        row = table.filter(pl.col("step") == step).row(0, named=True)
        for c in SENSORS + LEVELS[motor]:
            assert _same(phi[c], row[c]), (segment, c, phi[c], row[c])
        assert any(row[c] != 0.0 for c in LEVELS[motor]) or segment == "push"


def test_rollout_features_equal_featurize_on_the_rollout_log(run_dir, demo, tmp_path):
    log, track = demo
    segment, fit = policy_fit(run_dir)
    path = tmp_path / "rollout.mcap"
    res = rollout(log, track, segment, fit, horizon_factor=0.5, save_log=path)
    assert path.is_file() and len(res.features) > 0
    fz = sensor_featurizer(fit.basis.columns, motor=fit.motor)
    offline = featurize_stream(path, fz).columns
    assert len(offline["step"]) == len(res.features)
    # The rollout's log starts at the segment: featurize on it starts from rest (m = 0, no
    # sonar track, and no camera frame before the log's first), where the rollout had the
    # demonstration's history (`prime`, which holds the last frame's blobs). Every state column
    # agrees once the log holds one command and one frame: from its second row on (the cameras
    # run at half the control rate, so a segment that starts between frames has none at row 0).
    assert any(c.startswith("m.") for c in fit.basis.columns)
    for c in fit.basis.columns:
        for i, phi in enumerate(res.features):
            if i == 0 and c.startswith(("m.", "s.sonar_hole.")):
                continue
            if i == 0 and c.startswith("s.blob") and offline[c][0] is None:
                continue      # a segment that starts between two frames
            assert _same(phi[c], offline[c][i]), (c, i, phi[c], offline[c][i])
    # the logged commands are the policy's executed (clipped) actions
    from sas_pipe.featurize.config import FeaturizeConfig
    from sas_pipe.programs.registry import MOTORS
    from sas_pipe.programs.step import StepFeaturizer

    motor = StepFeaturizer([MOTORS[fit.motor]()], FeaturizeConfig().topics)
    logged = featurize_stream(path, motor).columns
    got = np.column_stack([logged[c] for c in fit.motor_columns])
    assert all(c.startswith("a.") for c in fit.motor_columns)
    np.testing.assert_allclose(got[1:], res.actions[1:], rtol=0, atol=1e-12)


def test_rollout_observer_sees_every_state_and_changes_nothing(run_dir, demo):
    """`rollout(observer=)` is called with each visited state (0 = the restored start, then one
    per step, then the end state) and the rollout's result is the same without it."""
    log, track = demo
    segment, fit = policy_fit(run_dir)
    seen: list[tuple[int, np.ndarray]] = []
    res = rollout(log, track, segment, fit, horizon_factor=0.3,
                  observer=lambda i, ep: seen.append((i, ep.robot.base_pose()[0])))
    plain = rollout(log, track, segment, fit, horizon_factor=0.3)
    n = len(res.base_xyz)
    assert [i for i, _ in seen] == (list(range(n - 1)) + [res.max_steps] if not res.success
                                    else list(range(n)))
    np.testing.assert_array_equal(np.array([p for _, p in seen]), res.base_xyz)
    np.testing.assert_array_equal(res.base_xyz, plain.base_xyz)
    np.testing.assert_array_equal(res.actions, plain.actions)
    assert res.residual == plain.residual and res.success == plain.success


def test_rollout_steer_sends_what_it_returns(run_dir, demo):
    """`rollout(steer=)` sees each step's levels and the policy's action, and what it returns
    is what runs: returning the policy's own action changes nothing; returning zero holds the
    levels (every executed increment 0), and the rollout then differs from the policy's."""
    log, track = demo
    segment, fit = policy_fit(run_dir)
    plain = rollout(log, track, segment, fit, horizon_factor=0.3)
    seen: list[int] = []

    def same(i, m, a):
        seen.append(i)
        assert m.shape == (len(fit.motor_columns),) == a.shape
        return a
    res = rollout(log, track, segment, fit, horizon_factor=0.3, steer=same)
    assert seen == list(range(len(plain.actions)))
    np.testing.assert_array_equal(res.actions, plain.actions)
    np.testing.assert_array_equal(res.base_xyz, plain.base_xyz)
    held = rollout(log, track, segment, fit, horizon_factor=0.3,
                   steer=lambda i, m, a: np.zeros_like(a))
    assert np.all(held.actions == 0.0)
    assert np.abs(plain.actions).max() > 0.0
    assert not (np.array_equal(held.base_xyz, plain.base_xyz)
                and np.array_equal(held.wrist_xyz, plain.wrist_xyz))


def test_reading_only_what_the_programs_read_changes_no_rollout(run_dir, demo, monkeypatch):
    """A rollout reads and builds only what its programs read: no sonar rays and no contact
    queries without a program reading them, only the read channels' messages, made as the
    log's reader would give them without CDR, camera frames as BMP. Every rollout, with and
    without camera programs, is the one that reading every sensor and building every channel
    through PNG, CDR and the logs' decoder gives: the same features, actions and states."""
    from sas_pipe.artifacts.selection import load_fits
    from sas_pipe.closedloop import rollout as rollout_module
    from sas_pipe.robot.spangle.mcap_log import McapSink
    from sas_pipe.robot.spangle.sensors import ContactSensors, SonarRing

    log, track = demo
    segment, chosen = policy_fit(run_dir)
    fits = load_fits(run_dir)
    camera = next((f for (s, _), f in fits.items() if s == segment
                   and any(c.startswith("s.blob") for c in f.state_columns)), None)
    cases = [chosen] + ([camera] if camera is not None else [])
    assert not any(c.startswith("s.sonar") for f in cases for c in f.state_columns)
    scans: list[int] = []
    plain_scan, plain_contacts = SonarRing.read, ContactSensors.read
    monkeypatch.setattr(SonarRing, "read", lambda self: scans.append(1) or plain_scan(self))
    reduced = [rollout(log, track, segment, fit, horizon_factor=0.5) for fit in cases]
    assert scans == []                       # no program reads the sonar: no rays cast

    built: list[object] = []
    every_channel = McapSink.control_step

    def build_all(self, ep, d, topics=None):
        built.append(topics)
        return every_channel(self, ep, d)    # every channel, as record writes them

    def read_all(ep, fz, demo_id, all_cameras=False, robot=None):
        online = OnlineFeatures(ep, fz, demo_id, all_cameras, direct=False, robot=robot)
        online.read_topics = None   # every sensor read
        return online

    monkeypatch.setattr(McapSink, "control_step", build_all)
    monkeypatch.setattr(rollout_module, "OnlineFeatures", read_all)
    monkeypatch.setattr(ContactSensors, "read", lambda self: scans.append(2) or
                        plain_contacts(self))
    full = [rollout(log, track, segment, fit, horizon_factor=0.5) for fit in cases]
    assert built and all(t is not None for t in built)    # the rollouts did ask for fewer
    assert 1 in scans and 2 in scans
    for a, b in zip(reduced, full):
        assert (a.success, a.steps, a.residual) == (b.success, b.steps, b.residual)
        np.testing.assert_array_equal(a.actions, b.actions)
        np.testing.assert_array_equal(a.base_xyz, b.base_xyz)
        np.testing.assert_array_equal(a.wrist_xyz, b.wrist_xyz)
        np.testing.assert_array_equal(a.off_support, b.off_support)
        assert a.features == b.features


def _same_message(x, y, path: str) -> None:
    """x and y are the same message: the same classes, dtypes and values bit for bit."""
    import dataclasses

    assert type(x) is type(y), (path, type(x), type(y))
    if isinstance(x, np.ndarray):
        assert (x.dtype, x.shape, x.tobytes()) == (y.dtype, y.shape, y.tobytes()), path
    elif dataclasses.is_dataclass(x):
        for f in dataclasses.fields(x):
            _same_message(getattr(x, f.name), getattr(y, f.name), f"{path}.{f.name}")
    elif isinstance(x, list):
        assert len(x) == len(y), path
        for i, (u, v) in enumerate(zip(x, y)):
            _same_message(u, v, f"{path}[{i}]")
    else:
        assert x == y, (path, x, y)


def test_direct_messages_are_what_the_log_reader_gives(demo):
    """Every channel of an observed camera step, built directly (`as_read`), is the object
    that CDR encoding and the logs' decoder give (float32 fields rounded, numeric sequences
    as numpy arrays); a camera frame's BMP decodes to the pixels of its PNG."""
    from sas_pipe.programs.blob_detect import decode_bgr

    log, _ = demo
    segment = "grasp"
    ep = restore_segment_start(log, segment)
    try:
        fz = sensor_featurizer(["s.arm.q0"], motor="arm")
        direct = OnlineFeatures(ep, fz, log.demo_id, all_cameras=True)
        via_log = OnlineFeatures(ep, fz, log.demo_id, all_cameras=True, direct=False)
        assert direct.read_topics is None   # every sensor read
        step = log.spans[segment].first_step
        step += -step % ep.cfg.camera_every          # a step with camera frames
        data = via_log.observe(step)
        every = set(via_log.channels)
        got, want = direct.messages(data, every), via_log.messages(data, every)
    finally:
        ep.close()
    assert [t for t, _ in got] == [t for t, _ in want] and len(got) == len(every)
    images = 0
    for (topic, a), (_, b) in zip(got, want):
        if topic.endswith("/image/compressed"):
            assert (a.format, b.format) == ("bmp", "png")
            assert np.array_equal(decode_bgr(a.data), decode_bgr(b.data))
            images += 1
        else:
            _same_message(a, b, topic)
    assert images == 2


def test_the_segment_clock_fed_once_per_skill_leaves_the_labels_as_every_step_does(demo):
    """No program reads the segment clock: its message is fed on the first step and when the
    skill changes, and the featurizer's labels are the ones feeding it every step gives."""
    log, _ = demo
    segment = "approach"
    step0 = log.spans[segment].first_step
    labels = []
    for every_step in (False, True):
        ep = restore_segment_start(log, segment)
        try:
            fz = sensor_featurizer(["s.sonar_object.angle_center"], motor="navigation")
            online = OnlineFeatures(ep, fz, log.demo_id)
            seen = []
            for i in range(4):
                if i == 2:
                    ep.skill = ep.skill + 1      # a chain's next skill takes over
                if every_step:
                    data = online.observe(step0 + i)
                    for topic, msg in online.messages(data):
                        fz.update(topic, msg)
                else:
                    online.step(step0 + i)
                seen.append((fz.segment_index, fz.segment, fz.phase, fz.phase_index))
                fz.end_step()
            labels.append(seen)
        finally:
            ep.close()
    assert labels[0] == labels[1]
    assert labels[0][1][1] == segment and labels[0][2][1] != segment

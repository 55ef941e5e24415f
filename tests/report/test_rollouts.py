"""evaluate's rollouts in the recording: one pair of line strips (base, wrist) per rollout, in
a 3D view per segment; a run that was never evaluated has none."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from sas_pipe.evaluate.stage import EVALUATE_DIR, EVALUATION_FILE, PATHS_FILE
from sas_pipe.report import recording as R
from sas_pipe.report.readback import blueprint_views, component_values, read_recording
from sas_pipe.report.rollouts import read_rollouts
from tests.report.conftest import reported_with

ROLES = [("replay", "demonstration", True), ("chosen", "DoorBlob", True),
         ("runner_up", "HandleBlob@arm", False)]


def write_evaluation(run_dir, demos=("demo-000101", "demo-000102"), segments=("approach", "push")):
    """A small evaluate output: every (demo, segment, role) has a path of 3 + i steps."""
    rows, paths = [], []
    for d, demo in enumerate(demos):
        for s, seg in enumerate(segments):
            for r, (role, abstraction, success) in enumerate(ROLES):
                n = 3 + d + s + r
                # the columns evaluate's own summary section reads, too
                rows.append({"demo_id": demo, "segment": seg, "segment_index": s, "role": role,
                             "abstraction": abstraction, "success": success, "heldout": True,
                             "steps": n, "demo_steps": 10, "max_steps": 15,
                             "step_ratio": n / 10, "action_dist": 0.1,
                             "path_dist_base_m": 0.01, "path_dist_wrist_m": 0.02})
                for k in range(n):
                    paths.append({"demo_id": demo, "segment": seg, "role": role,
                                  "abstraction": abstraction, "step": k,
                                  "base_x": 0.1 * k, "base_y": float(d), "base_z": 0.09,
                                  "wrist_x": 0.1 * k + 0.3, "wrist_y": float(d), "wrist_z": 0.5})
    out = run_dir / EVALUATE_DIR
    out.mkdir(parents=True, exist_ok=True)
    pl.DataFrame(rows).write_parquet(out / EVALUATION_FILE)
    # written shuffled: the reader must order steps itself
    pl.DataFrame(paths).sample(fraction=1.0, shuffle=True, seed=3).write_parquet(out / PATHS_FILE)
    return rows


@pytest.fixture(scope="module")
def evaluated(unreported_run, tmp_path_factory):
    return reported_with(unreported_run, tmp_path_factory, "evaluated", write_evaluation)


def test_rollouts_are_read_in_segment_demo_and_role_order(evaluated):
    run, rows, _ = evaluated
    got = read_rollouts(run)
    assert len(got) == len(rows)
    assert [(r.segment, r.demo_id, r.role) for r in got][:3] == [
        ("approach", "demo-000101", "replay"), ("approach", "demo-000101", "chosen"),
        ("approach", "demo-000101", "runner_up")]
    first = got[0]
    np.testing.assert_allclose(first.base_xyz[:, 0], [0.0, 0.1, 0.2])  # steps in order
    assert first.wrist_xyz.shape == (3, 3)


def test_every_rollout_is_in_the_recording_with_its_path(evaluated):
    _, rows, result = evaluated
    contents = read_recording(result.recording)
    strips = [e for e in contents.static if e.startswith(R.ROLLOUTS_ROOT + "/")]
    assert len(strips) == 2 * len(rows)
    entity = f"{R.ROLLOUTS_ROOT}/push/demo-000102/runner_up/base"
    (strip,) = component_values(result.recording, entity, "LineStrips3D:strips", static=True)
    assert len(strip[0]) == 3 + 1 + 1 + 2  # demo 1, segment 1, role 2
    (label,) = component_values(result.recording, entity, "LineStrips3D:labels", static=True)
    assert label == ["runner_up: HandleBlob@arm (goal missed)"]


def test_one_rollout_view_per_evaluated_segment(evaluated):
    _, _, result = evaluated
    views = [v for v in blueprint_views(result.recording) if v[2].startswith(R.ROLLOUTS_ROOT)]
    assert sorted(v[2] for v in views) == ["/rollouts/approach", "/rollouts/push"]
    assert {v[0] for v in views} == {"3D"}


def test_a_run_never_evaluated_has_no_rollouts(reported_run):
    _, result = reported_run
    contents = read_recording(result.recording)
    assert not [e for e in {**contents.static, **contents.rows} if e.startswith(R.ROLLOUTS_ROOT)]
    assert not [v for v in blueprint_views(result.recording) if v[2].startswith(R.ROLLOUTS_ROOT)]

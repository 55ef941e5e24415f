"""refine's learning curves in the recording: one success-rate and one mean-return series per
(segment, space, start) on the `episode` timeline, in a view per refined segment; a run that was
never refined has none."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from sas_pipe.errors import InputFileError
from sas_pipe.refine.outputs import CURVES_FILE, REFINE_DIR
from sas_pipe.report import recording as R
from sas_pipe.report.readback import blueprint_views, component_values, read_recording
from sas_pipe.report.refine_curves import read_curves
from tests.report.conftest import reported_with

SPACES = [("chosen", "DoorBlob"), ("worst", "Arm")]


def write_curves(run_dir, segments=("push", "grasp")) -> pl.DataFrame:
    """Curves of 4 batches of 6 episodes; success = (segment, space, start)-specific values."""
    rows = []
    for s, seg in enumerate(segments):
        for k, (space, abstraction) in enumerate(SPACES):
            for start in ("fitted", "zero"):
                for batch in range(4):
                    rows.append({"segment": seg, "space": space, "abstraction": abstraction,
                                 "motor": "navigation", "start": start, "batch": batch,
                                 "samples": 2 * batch, "episode": 6 * batch,
                                 "success_rate": (s + k + batch + (start == "zero")) / 10,
                                 "mean_return": -100.0 + 10 * batch - s, "n_eval": 3})
    frame = pl.DataFrame(rows)
    out = run_dir / REFINE_DIR
    out.mkdir(parents=True, exist_ok=True)
    # written shuffled: the reader orders each curve by episode itself
    frame.sample(fraction=1.0, shuffle=True, seed=5).write_parquet(out / CURVES_FILE)
    return frame


@pytest.fixture(scope="module")
def refined(unreported_run, tmp_path_factory):
    return reported_with(unreported_run, tmp_path_factory, "refined", write_curves)


def test_curves_are_read_whole_and_in_episode_order(refined):
    run, _, _ = refined
    curves = read_curves(run)
    assert len(curves) == 2 * 2 * 2
    c = next(c for c in curves if (c.segment, c.space, c.start) == ("grasp", "worst", "zero"))
    assert c.abstraction == "Arm"
    np.testing.assert_array_equal(c.episode, [0, 6, 12, 18])
    np.testing.assert_allclose(c.success_rate, [0.3, 0.4, 0.5, 0.6])


def test_every_curve_is_in_the_recording_with_its_values(refined):
    _, frame, result = refined
    contents = read_recording(result.recording)
    series = sorted(e for e in contents.rows if e.startswith(R.REFINE_ROOT + "/"))
    assert len(series) == 2 * frame.select("segment", "space", "start").unique().height
    assert all(contents.rows[e] == 4 for e in series)
    assert all(contents.timelines[e] == {R.EPISODE_TIMELINE} for e in series)
    entity = f"{R.REFINE_ROOT}/push/chosen/fitted/mean_return"
    got = component_values(result.recording, entity, "Scalars:scalars",
                           timeline=R.EPISODE_TIMELINE)
    np.testing.assert_allclose(np.ravel(got), [-100.0, -90.0, -80.0, -70.0])
    (name,) = component_values(result.recording, entity, "SeriesLines:names", static=True)
    assert name == ["chosen DoorBlob (from fitted)"]


def test_one_view_pair_per_refined_segment(refined):
    _, _, result = refined
    views = [v for v in blueprint_views(result.recording) if v[2].startswith(R.REFINE_ROOT)]
    assert sorted(v[1] for v in views) == ["grasp: mean return", "grasp: success rate",
                                           "push: mean return", "push: success rate"]


def test_a_run_never_refined_has_no_curves(reported_run):
    _, result = reported_run
    contents = read_recording(result.recording)
    assert not [e for e in {**contents.static, **contents.rows} if e.startswith(R.REFINE_ROOT)]


def test_a_damaged_curves_file_is_a_one_line_error(tmp_path):
    (tmp_path / REFINE_DIR).mkdir()
    (tmp_path / REFINE_DIR / CURVES_FILE).write_bytes(b"not parquet")
    with pytest.raises(InputFileError, match="cannot read the learning curves"):
        read_curves(tmp_path)

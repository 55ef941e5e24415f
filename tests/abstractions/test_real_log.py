"""The programs on a real recorded demonstration against the simulator's truth in its /tf.

One default demonstration (seed 0), recorded by the real recorder (PyBullet) once per suite, is
then featurized by the stage and checked by sas_pipe/robot/spangle/testing/featurize_truth.py, which the featurizer does
not use: door blob centroid vs the door panel's centre projected through the camera, nulls vs
the panel's visibility, sonar hole vs the true bearing of the doorway's open part.
"""

import shutil

import polars as pl
import pytest

from sas_pipe import constants as C
from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.featurize.stage import featurize
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing.featurize_truth import check_log
from tests.abstractions.sonar_truth import sonar_hole_errors


@pytest.fixture(scope="module")
def real_run(recorded_logs, tmp_path_factory):
    """One real default demonstration (seed 0, recorded once for the suite in tests/conftest.py)."""
    run = tmp_path_factory.mktemp("real")
    (run / C.LOGS_DIR).mkdir()
    shutil.copy(recorded_logs / "demo-000000.mcap", run / C.LOGS_DIR / "demo-000000.mcap")
    return run


@pytest.fixture(scope="module")
def truth(real_run):
    return check_log(real_run / C.LOGS_DIR / "demo-000000.mcap", "left")


def test_featurize_a_real_log(real_run, truth):
    summary = featurize(real_run, FeaturizeConfig())
    assert summary.written == 1 and not summary.failures
    df = pl.read_parquet(real_run / C.FEATURES_DIR / "demo-000000.parquet")
    assert df.height == truth["steps"]
    assert df["segment"].unique(maintain_order=True).to_list() == list(SC.SEGMENTS)
    # The door is in view until the robot has passed it (at the end of traverse the open panel
    # leaves the view: the next tests check the blob is null exactly then), the arm always has
    # a reading, commands vary.
    door_null = df.filter(pl.col("s.blob.door.x").is_null())["segment"].unique().to_list()
    assert door_null in ([], ["traverse"]) and df["s.arm.q0"].null_count() == 0
    assert df["m.navigation.speed"].std() > 0 and df["m.arm.q1"].std() > 0


def test_door_blob_centroid_is_the_projected_door_within_5_percent(truth):
    door = truth["door"]
    # the panel's centre is in view with the blob over most of the log; it leaves the view
    # near the door while part of the panel is still seen (seed 0: 780 of 890 steps, 87.6 %,
    # with the base pushing the door open from close up; the next assertions compare the blob
    # with the part in view)
    assert door["both"] > 0.85 * truth["steps"]
    assert door["median_err_pct_width"] < 5.0  # vs the panel's centre
    # Near the door only part of the panel is in view: against the centroid of the part that
    # projects into the image the blob is much closer still.
    visible = truth["door_visible"]
    # (the door leaves the view at the end of traverse, 0.9 m past the wall: 89 % of seed 0's
    # steps on the world with the arm pushing, 84.5 % (752 of 890) with the base pushing;
    # where the other steps lie was not examined)
    assert visible["steps"] > 0.8 * truth["steps"]
    assert visible["median_err_pct_width"] < 3.0


def test_door_blob_is_null_exactly_when_no_part_of_the_panel_is_in_view(truth):
    door = truth["door"]
    assert door["null_panel_in_view"] == 0  # never missed while in view
    assert door["pred_only"] == 0  # never null while its centre is in view
    # seen -> part is in view; except (seed 0) 2 steps at the end of traverse with the blob in
    # the image's bottom-left corner (x 0.013, y 0.94) as the robot passes the open panel's free
    # edge, which truth.py's room-face polygon does not include
    assert 0 <= door["blob_only"] - door["blob_only_panel_in_view"] <= 2


def test_handle_blob_tracks_the_handle(truth):
    handle = truth["handle"]
    assert handle["median_err_pct_width"] < 5.0
    # the handle is too small to be detected over the start of the approach (issue 10), and the
    # gripper hides it for part of turn and reposition: seen in 66 % of seed 0's steps
    assert handle["both"] > 0.6 * truth["steps"]


def test_sonar_hole_is_seen_while_the_door_is_open(truth):
    """The hole is reported at most steps with the door open. Its bearing is checked by the
    next test against the program's own definition (an aim point half the hole's width ahead
    of the base, tests/abstractions/sonar_truth.py); this truth's bearing is of the open part's
    centre, another quantity (median difference 13.8 degrees on seed 0 of the current world)."""
    hole = truth["opening_bearing"]
    assert hole["open_steps"] > 20
    assert hole["hole_seen"] >= 0.5 * hole["open_steps"]


def test_sonar_hole_bearing_holds_through_the_doorway(real_run):
    """The hole's bearing against the doorway's open passage (from /tf, tests/abstractions/
    sonar_truth.py) on seed 0: within 15 degrees at the 90th percentile until the base is past
    the wall (seed 0: p90 3.3 in the room, 5.8 in the doorway), seen at every step in the
    doorway but 5 %, no jamb jumps there, and no hole reported with the door not open."""
    got = sonar_hole_errors(real_run / C.LOGS_DIR / "demo-000000.mcap")
    for phase in ("room", "doorway"):
        assert got[phase]["seen"] > 0 and got[phase]["center"]["p90_deg"] <= 15.0, got[phase]
    assert got["doorway"]["seen"] >= 0.95 * got["doorway"]["open_steps"]
    assert got["jamb_jumps"]["room"] == got["jamb_jumps"]["doorway"] == 0
    assert got["seen_door_not_open"] == 0

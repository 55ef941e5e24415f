"""Another robot's bag: only standard ROS 2 message types, its own topic names, no sas-pipe
Segment or Contacts topic, no sas_pipe metadata (issue 33's first "must show").

The two recorded demonstrations, rewritten by rosbags' own Writer (mcap storage) under other
topic names and without the two custom topics, featurize with a topic config to the original
tables in every column the stock topics carry (all but the labels, which are null), and
`sas-pipe segment` then `select --segments auto` run on them.
"""

from __future__ import annotations

import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.cli import main
from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.featurize.stage import featurize_log, program_specs
from sas_pipe.logs import open_log
from sas_pipe.programs.registry import all_programs
from sas_pipe.robot.spangle import constants as SC
from tests.abstractions.test_unlabelled import SMALL_LIBRARY
from tests.logs.bags import rewrite_as_bag

DEMOS = ["demo-000000", "demo-000001"]
LABELS = ["segment", "segment_index", "phase", "phase_index"]
# another robot's names for the topics the programs read
RENAME = {
    SC.TOPIC_JOINT_STATES: "/mobile_manipulator/joint_states",
    SC.TOPIC_SONAR: "/mobile_manipulator/ultrasonic/scan",
    SC.TOPIC_CAMERA_LEFT_IMAGE: "/mobile_manipulator/front_camera/image_raw/compressed",
    SC.TOPIC_CAMERA_RIGHT_IMAGE: "/mobile_manipulator/front_camera_2/image_raw/compressed",
    SC.TOPIC_CAMERA_LEFT_INFO: "/mobile_manipulator/front_camera/camera_info",
    SC.TOPIC_CAMERA_RIGHT_INFO: "/mobile_manipulator/front_camera_2/camera_info",
    SC.TOPIC_CMD_VEL: "/mobile_manipulator/base/cmd_vel",
    SC.TOPIC_ARM_COMMAND: "/mobile_manipulator/arm/joint_command",
}
TOPIC_ARGS = [
    "--topic", f"joint_states={RENAME[SC.TOPIC_JOINT_STATES]}",
    "--topic", f"sonar={RENAME[SC.TOPIC_SONAR]}",
    "--topic", f"camera={RENAME[SC.TOPIC_CAMERA_LEFT_IMAGE]}",
    "--topic", f"cmd_vel={RENAME[SC.TOPIC_CMD_VEL]}",
    "--topic", f"arm_command={RENAME[SC.TOPIC_ARM_COMMAND]}",
]
CUSTOM = [SC.TOPIC_SEGMENT, SC.TOPIC_CONTACTS]


def invoke(*args):
    result = CliRunner().invoke(main, [*map(str, args)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exc_info
    return result


@pytest.fixture(scope="module")
def stock_run(recorded_logs, tmp_path_factory):
    run = tmp_path_factory.mktemp("stock") / "run"
    for demo in DEMOS:
        rewrite_as_bag(recorded_logs / f"{demo}.mcap", run / C.LOGS_DIR / demo, "mcap",
                       metadata=False, rename=RENAME, drop=CUSTOM)
    return run


def test_the_bag_holds_only_standard_types_under_other_names(stock_run, recorded_logs):
    with open_log(stock_run / C.LOGS_DIR / DEMOS[0]) as bag, \
            open_log(recorded_logs / f"{DEMOS[0]}.mcap") as orig:
        assert not any(ty.startswith("sas_pipe_msgs/") for ty in bag.topics.values())
        assert not set(bag.topics) & set(SC.TOPIC_TYPES) - {C.TOPIC_TF}
        assert bag.metadata == {}
        assert {RENAME.get(t, t): n for t, n in orig.counts.items() if t not in CUSTOM} \
            == bag.counts


def test_featurize_with_a_topic_config_gives_the_original_table(stock_run, recorded_logs,
                                                               tmp_path):
    bare = invoke("featurize", stock_run)
    assert bare.exit_code == 4 and "Traceback" not in bare.output
    (line, *_) = [x for x in bare.stderr.splitlines() if x.startswith("error:")]
    # every role without a channel is named, with the log's channel of its type to map
    for role, old in [("joint_states", SC.TOPIC_JOINT_STATES), ("sonar", SC.TOPIC_SONAR),
                      ("cmd_vel", SC.TOPIC_CMD_VEL), ("arm_command", SC.TOPIC_ARM_COMMAND)]:
        assert f"{role} needs {SC.TOPIC_TYPES[old]}" in line
    # with --clock auto the labels are not missing, and the fix it names is the right one: the
    # two JointState channels go to the roles their names say, each to one role
    assert "segment" not in line.split(": ", 2)[2]
    assert line.split("to use the log's channels: ")[1].split() == TOPIC_ARGS
    assert not list((stock_run / C.FEATURES_DIR).glob("*.parquet"))   # nothing half-written

    result = invoke("featurize", stock_run, *TOPIC_ARGS)
    assert result.exit_code == 0, result.output
    assert "no segment labels" in result.stderr
    for demo in DEMOS:
        table = pl.read_parquet(stock_run / C.FEATURES_DIR / f"{demo}.parquet")
        original = tmp_path / f"{demo}.parquet"
        featurize_log(recorded_logs / f"{demo}.mcap", original, dict(FeaturizeConfig().topics),
                      program_specs(all_programs()))
        original = pl.read_parquet(original)
        for c in LABELS:
            assert table[c].null_count() == table.height, c
        assert table.height == original.height > 100
        assert table.drop(LABELS).equals(original.drop(LABELS))


def test_segment_then_select_auto_on_the_stock_bags(stock_run, tmp_path):
    library = tmp_path / "small.toml"
    library.write_text(SMALL_LIBRARY)
    lib = ["--abstractions", library]
    assert invoke("featurize", stock_run, *TOPIC_ARGS, *lib).exit_code == 0
    seg = invoke("segment", stock_run, *lib)
    assert seg.exit_code == 0, seg.output
    sel = invoke("select", stock_run, "--segments", "auto", "--no-trends", *lib)
    assert sel.exit_code == 0, sel.output
    chosen = pl.read_parquet(stock_run / "selection" / "selection.parquet")
    segments = pl.read_parquet(stock_run / "segmentation" / "segments.parquet")
    assert set(chosen["segment"]) == set(segments["skill"]) and chosen.height > 0
    assert chosen["n_demos"].max() == 2


@pytest.mark.parametrize("every_step", [False, True])
def test_skill_labels_from_a_string_topic(recorded_logs, tmp_path, every_step):
    """A robot's own skill-label topic (std_msgs/String, published when the skill changes or
    at every step) gives the recorded segment labels; the steps stay the joint states'."""
    from tests.logs.bags import string_labelled_bag

    demo = DEMOS[0]
    run = tmp_path / "run"
    (run / C.LOGS_DIR).mkdir(parents=True)
    string_labelled_bag(recorded_logs / f"{demo}.mcap", run / C.LOGS_DIR / demo, "/robot/skill",
                        every_step)
    result = invoke("featurize", run, "--topic", "segment=/robot/skill")
    assert result.exit_code == 0, result.output
    assert "no segment labels" not in result.stderr
    table = pl.read_parquet(run / C.FEATURES_DIR / f"{demo}.parquet")
    original = tmp_path / "orig.parquet"
    featurize_log(recorded_logs / f"{demo}.mcap", original, dict(FeaturizeConfig().topics),
                  program_specs(all_programs()))
    original = pl.read_parquet(original)
    assert table.height == original.height
    assert table["segment"].to_list() == original["segment"].to_list()
    assert table["segment_index"].to_list() == original["segment_index"].to_list()
    assert table["segment"].n_unique() == len(SC.SEGMENTS)
    assert table["phase"].null_count() == table.height   # a String names no controller phase
    assert table.drop(LABELS).equals(original.drop(LABELS))
    # the recorded segments' select accepts the tables: their labels are there
    sel = invoke("select", run, "--no-trends", "--bootstrap", "0")
    assert sel.exit_code == 0, sel.output

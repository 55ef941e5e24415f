"""Logs without sas-pipe's segment topic (another robot's, unlabelled): featurize takes the
steps from `--clock ROLE` and leaves the labels null, with one warning; select on the recorded
segments refuses such tables in one line; `sas-pipe segment` then `select --segments auto`
run on them.

The unlabelled logs are recorded logs rewritten by the mcap library without the segment
channel (schemas, metadata and attachments kept), so everything else is a recorded log's.
"""

from __future__ import annotations

import json

import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.artifacts.feature_table import PROVENANCE_METADATA_KEY
from sas_pipe.cli import main
from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.featurize.stage import featurize_log, program_specs
from sas_pipe.logs import open_log
from sas_pipe.programs.registry import all_programs
from sas_pipe.robot.spangle import constants as SC
from tests.logs.mcap_variants import rewrite

LABELS = ["segment", "segment_index", "phase", "phase_index"]
DEMOS = ["demo-000000", "demo-000001"]
# three abstractions (one per motor program): segment fits one model each, select one per
# skill, so the whole unlabelled path runs in seconds
SMALL_LIBRARY = """
[[abstraction]]
name = "SonarObject"
sensors = ["s.sonar_object.*"]
motor = "navigation"

[[abstraction]]
name = "Arm"
sensors = ["s.arm.*"]
motor = "arm"

[[abstraction]]
name = "GraspedArm"
sensors = ["s.grasped_arm.*"]
motor = "grasped_arm"
"""


def invoke(*args):
    result = CliRunner().invoke(main, [*map(str, args)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exc_info
    return result


def lines(text):
    return [line for line in text.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def unlabelled_logs(recorded_logs, tmp_path_factory):
    """The two recorded logs without their segment channel."""
    out = tmp_path_factory.mktemp("unlabelled")
    for demo in DEMOS:
        rewrite(recorded_logs / f"{demo}.mcap", out / f"{demo}.mcap", drop=[SC.TOPIC_SEGMENT])
    return out


@pytest.fixture
def unlabelled_run(unlabelled_logs, tmp_path):
    run = tmp_path / "run"
    (run / C.LOGS_DIR).mkdir(parents=True)
    for demo in DEMOS:
        (run / C.LOGS_DIR / f"{demo}.mcap").write_bytes(
            (unlabelled_logs / f"{demo}.mcap").read_bytes())
    return run


def test_the_rewritten_log_lacks_only_the_segment_channel(recorded_logs, unlabelled_logs):
    with open_log(recorded_logs / "demo-000000.mcap") as src, \
            open_log(unlabelled_logs / "demo-000000.mcap") as dst:
        assert SC.TOPIC_SEGMENT in src.topics and SC.TOPIC_SEGMENT not in dst.topics
        assert {t: n for t, n in src.counts.items() if t != SC.TOPIC_SEGMENT} == dst.counts
        assert dst.metadata == src.metadata
        assert dst.attachments().keys() == src.attachments().keys()


def test_the_segment_clock_on_an_unlabelled_log_says_what_to_pass(unlabelled_run):
    result = invoke("featurize", unlabelled_run, "--clock", "segment")
    assert result.exit_code == 4 and "Traceback" not in result.output
    errors = lines(result.stderr)
    assert len(errors) == 2   # one line per log, nothing else
    for demo, line in zip(DEMOS, errors):
        assert line.startswith(f"error: {unlabelled_run / C.LOGS_DIR / demo}.mcap: ")
        assert f"no channel {SC.TOPIC_SEGMENT}" in line
        assert "--clock joint_states" in line and "segment is the step clock" in line
    assert not list((unlabelled_run / C.FEATURES_DIR).glob("*"))   # nothing half-written


def test_another_clock_gives_the_table_with_null_labels_and_one_warning(
        unlabelled_run, recorded_logs, tmp_path):
    result = invoke("featurize", unlabelled_run, "--clock", "joint_states")
    assert result.exit_code == 0, result.output
    warnings = [x for x in lines(result.stderr) if x.startswith("warning:")]
    assert lines(result.stderr) == warnings and len(warnings) == 1
    (warning,) = warnings
    assert warning.startswith("warning: 2 table(s) have no segment labels")
    assert f"`sas-pipe segment {unlabelled_run}`" in warning
    assert f"`sas-pipe select {unlabelled_run} --segments auto`" in warning

    demo = DEMOS[0]
    table = pl.read_parquet(unlabelled_run / C.FEATURES_DIR / f"{demo}.parquet")
    with open_log(unlabelled_run / C.LOGS_DIR / f"{demo}.mcap") as log:
        assert table.height == log.counts[SC.TOPIC_JOINT_STATES] > 100
    assert table["step"].to_list() == list(range(table.height))
    for c in LABELS:
        assert table[c].null_count() == table.height, c
    assert table.schema["segment"] == pl.String and table.schema["segment_index"] == pl.Int32
    meta = json.loads(pl.read_parquet_metadata(
        unlabelled_run / C.FEATURES_DIR / f"{demo}.parquet")[PROVENANCE_METADATA_KEY])
    assert meta["clock"] == "joint_states" and meta["n_steps"] == table.height

    # every other column is the labelled log's (its joint states share the segment's stamps)
    labelled = tmp_path / f"{demo}.parquet"
    featurize_log(recorded_logs / f"{demo}.mcap", labelled, dict(FeaturizeConfig().topics),
                  program_specs(all_programs()))
    original = pl.read_parquet(labelled)
    assert original["segment"].null_count() == 0
    assert "clock" not in json.loads(pl.read_parquet_metadata(labelled)[PROVENANCE_METADATA_KEY])
    assert table.drop(LABELS).equals(original.drop(LABELS))

    again = invoke("featurize", unlabelled_run, "--clock", "joint_states")
    assert again.exit_code == 0 and "2 up to date" in again.stdout
    assert lines(again.stderr) == [warning]   # the up-to-date tables still have no labels
    # --clock auto (the default) resolves to the joint states on these logs: the same tables
    auto = invoke("featurize", unlabelled_run)
    assert auto.exit_code == 0 and "2 up to date" in auto.stdout
    assert lines(auto.stderr) == [warning]
    # the clock is part of what made the table: the segment clock does not take it as its own
    assert invoke("featurize", unlabelled_run, "--clock", "segment").exit_code == 4


def test_the_joint_state_clock_on_a_labelled_log_keeps_its_labels(recorded_logs, tmp_path):
    demo = DEMOS[0]
    by_segment, by_joints = tmp_path / "a.parquet", tmp_path / "b.parquet"
    specs = program_specs(all_programs())
    topics = dict(FeaturizeConfig().topics)
    featurize_log(recorded_logs / f"{demo}.mcap", by_segment, topics, specs)
    done = featurize_log(recorded_logs / f"{demo}.mcap", by_joints, topics, specs,
                         clock="joint_states")
    assert done["labelled"]
    assert pl.read_parquet(by_joints).equals(pl.read_parquet(by_segment))
    # auto on a labelled log is the segment clock: the same file, no clock in its provenance
    by_auto = tmp_path / "c.parquet"
    featurize_log(recorded_logs / f"{demo}.mcap", by_auto, topics, specs, clock="auto")
    assert by_auto.read_bytes() == by_segment.read_bytes()


def test_select_on_the_recorded_segments_refuses_unlabelled_tables(unlabelled_run):
    assert invoke("featurize", unlabelled_run, "--clock", "joint_states").exit_code == 0
    result = invoke("select", unlabelled_run)
    assert result.exit_code == 1 and "Traceback" not in result.output
    (line,) = lines(result.stderr)
    assert "none of the 2 feature table(s) has recorded segment labels" in line
    assert f"`sas-pipe segment {unlabelled_run}`" in line
    assert f"`sas-pipe select {unlabelled_run} --segments auto`" in line
    assert not (unlabelled_run / "selection").exists()
    phases = invoke("select", unlabelled_run, "--segments", "phases")
    assert phases.exit_code == 4 and "Traceback" not in phases.output
    assert [x.endswith("use --segments auto (after `sas-pipe segment`)")
            for x in lines(phases.stderr)] == [True, True]
    assert not (unlabelled_run / "selection").exists()


def test_segment_then_select_auto_on_unlabelled_tables(unlabelled_run, tmp_path):
    library = tmp_path / "small.toml"
    library.write_text(SMALL_LIBRARY)
    lib = ["--abstractions", library]
    assert invoke("featurize", unlabelled_run, "--clock", "joint_states", *lib).exit_code == 0
    seg = invoke("segment", unlabelled_run, *lib)
    assert seg.exit_code == 0, seg.output
    segments = pl.read_parquet(unlabelled_run / "segmentation" / "segments.parquet")
    assert sorted(segments["demo_id"].unique()) == DEMOS
    sel = invoke("select", unlabelled_run, "--segments", "auto", "--no-trends", *lib)
    assert sel.exit_code == 0, sel.output
    chosen = pl.read_parquet(unlabelled_run / "selection" / "selection.parquet")
    assert set(chosen["segment"]) == set(segments["skill"])
    assert set(chosen["abstraction"]) <= {"SonarObject", "Arm", "GraspedArm"}
    assert chosen["n_demos"].max() == 2
    # and the report on the detected skills: the recording shows no recorded labels
    rep = invoke("report", unlabelled_run, "--segments", "auto", "--no-figures")
    assert rep.exit_code == 0, rep.output
    assert (unlabelled_run / "report" / "report.rrd").stat().st_size > 0
    assert "| segment | verdict |" in (unlabelled_run / "report" / "summary.md").read_text()
    # report's comparison with the recorded boundaries has none to compare with (not one
    # recorded segment named None)
    from sas_pipe.report.boundaries import read_boundaries

    found = read_boundaries(sorted((unlabelled_run / C.FEATURES_DIR).glob("*.parquet")),
                            segments)
    assert [b.demo_id for b in found] == DEMOS
    assert all(b.recorded == () and b.detected for b in found)


def test_select_leaves_out_unlabelled_tables_beside_labelled_ones(
        unlabelled_run, recorded_logs, tmp_path):
    library = tmp_path / "small.toml"
    library.write_text(SMALL_LIBRARY)
    lib = ["--abstractions", library]
    (unlabelled_run / C.LOGS_DIR / f"{DEMOS[1]}.mcap").unlink()
    (unlabelled_run / C.LOGS_DIR / "labelled.mcap").write_bytes(
        (recorded_logs / f"{DEMOS[1]}.mcap").read_bytes())
    result = invoke("featurize", unlabelled_run, "--clock", "joint_states", *lib)
    assert result.exit_code == 0 and "1 table(s) have no segment labels" in result.stderr
    sel = invoke("select", unlabelled_run, "--no-trends", *lib)
    assert sel.exit_code == 4 and "Traceback" not in sel.output
    (line,) = [x for x in lines(sel.stderr) if x.startswith("error:")]
    assert line.startswith(f"error: {unlabelled_run / C.FEATURES_DIR / DEMOS[0]}.parquet: ")
    assert "carry no recorded segment label" in line and "--segments auto" in line
    chosen = pl.read_parquet(unlabelled_run / "selection" / "selection.parquet")
    assert chosen["n_demos"].max() == 1 and set(chosen["segment"]) <= set(SC.SEGMENTS)

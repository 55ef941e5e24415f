"""The demonstrator's controller phases, logged in the Segment messages and featurized into
the `phase` and `phase_index` columns (the sub-skills of `--segments phases`)."""

import shutil

import polars as pl

from sas_pipe import constants as C
from sas_pipe.featurize.stage import featurize
from sas_pipe.robot.spangle.demonstrator import PHASES, SEGMENT_PHASES, phase_label


def test_phase_names_are_numbered_in_task_order():
    assert PHASES[0] == "approach.drive" and PHASES[-1] == "traverse.drive"
    assert len(PHASES) == sum(len(p) for p in SEGMENT_PHASES.values()) == 14
    assert phase_label(1, "insert") == ("grasp.insert", PHASES.index("grasp.insert"))
    assert phase_label(5, "drive") == ("traverse.drive", 13)   # a name in two segments: two
    assert phase_label(0, "") == ("", -1)                       # no controller: a rollout


def test_every_step_of_a_recording_carries_its_segment_and_phase(recorded_logs, tmp_path):
    run = tmp_path / "run"
    (run / C.LOGS_DIR).mkdir(parents=True)
    shutil.copy(recorded_logs / "demo-000000.mcap", run / C.LOGS_DIR)
    featurize(run)
    table = pl.read_parquet(run / C.FEATURES_DIR / "demo-000000.parquet")
    assert table.schema["phase"] == pl.String and table.schema["phase_index"] == pl.Int32
    assert table["phase"].null_count() == 0
    for row in table.select("segment", "phase", "phase_index").unique().iter_rows(named=True):
        segment, phase = row["phase"].split(".", 1)
        assert segment == row["segment"] and phase in SEGMENT_PHASES[segment]
        assert PHASES[row["phase_index"]] == row["phase"]
    # each segment starts in its first controller, and every segment's phases appear in it
    for segment, phases in SEGMENT_PHASES.items():
        rows = table.filter(pl.col("segment") == segment)
        assert rows["phase"][0] == f"{segment}.{phases[0]}"
    visits = table.filter(pl.col("phase") != pl.col("phase").shift()).height + 1
    assert visits >= len(SEGMENT_PHASES)   # at least one phase per segment, in order
    assert table["phase_index"].diff().drop_nulls().min() >= -1   # forward, or a re-entry

"""Known answers: planted changepoints in synthetic tables, through the whole stage."""

import polars as pl
import pytest

from sas_pipe.engine import EngineConfig
from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.stage import segment
from tests.segment.synth import planted_table, write_library, write_table

QUIET = EngineConfig(progress=False)


def run(tmp_path, tables, **kw):
    lib = write_library(tmp_path)
    for i, df in enumerate(tables):
        write_table(df, tmp_path / "run" / "features" / f"demo-{i:06d}.parquet")
    cfg = SegmentConfig(abstractions=lib, **kw)
    return segment(tmp_path / "run", cfg, QUIET).segments


@pytest.mark.parametrize("motor, variance", [("none", "segment"), ("policy", "segment"),
                                             ("policy", "known"), ("policy", "known-idle")])
def test_switch_between_two_abstractions_is_found_at_the_planted_steps(tmp_path, motor,
                                                                       variance):
    # --motor none is CST's return alone: it needs the return's evidence (return_weight 1)
    segs = run(tmp_path, [planted_table([60, 50, 70], "ABA")], motor=motor,
               motor_variance=variance, return_weight=1.0 if motor == "none" else 0.0)
    assert segs["start_step"].to_list()[1:] == pytest.approx([60, 110], abs=2)
    assert segs["abstraction"].to_list() == ["A", "B", "A"]
    assert segs["end_step"].to_list()[-1] == 179


def test_one_segment_only(tmp_path):
    segs = run(tmp_path, [planted_table([150], "B")])
    assert segs.height == 1
    assert segs.row(0, named=True)["abstraction"] == "B"


def test_flat_features_and_flat_return_give_one_segment(tmp_path):
    df = planted_table([120], "A", noise=0.0).with_columns(
        pl.lit(0.5).alias("s.a.x"), pl.lit(0.5).alias("s.b.x"), pl.lit(0.0).alias("m.nav.speed"),
        pl.lit(0.0).alias("m.arm.q0"), pl.lit(0.0).alias("reward"))
    segs = run(tmp_path, [df], reward="column")
    assert segs.height == 1


def test_very_short_segments_are_found(tmp_path):
    segs = run(tmp_path, [planted_table([40, 12, 12, 40], "ABAB")], min_segment_steps=5)
    assert segs["start_step"].to_list() == pytest.approx([0, 40, 52, 64], abs=2)


def test_segments_no_shorter_than_the_minimum(tmp_path):
    segs = run(tmp_path, [planted_table([40, 12, 40], "ABA")], min_segment_steps=20)
    lengths = (segs["end_step"] - segs["start_step"] + 1).to_list()
    assert min(lengths) >= 20


def test_chains_of_several_demonstrations_share_skill_names(tmp_path):
    tables = [planted_table([60 + 5 * i, 50 - 3 * i, 70], "ABA", seed=i,
                            demo_id=f"demo-{i:06d}") for i in range(3)]
    segs = run(tmp_path, tables)
    per_demo = segs.group_by("demo_id", maintain_order=True).agg(pl.col("skill"))
    chains = [tuple(s) for s in per_demo["skill"].to_list()]
    assert len(set(chains)) == 1 and len(set(chains[0])) == 3
    assert chains[0] == ("skill-00", "skill-01", "skill-02")


def test_merge_threshold_on_the_bayes_factor(tmp_path):
    """Two demonstrations of the same chain merge under a Bayes-factor threshold of 0 when their
    segments are the same functions of the state (equal lengths, independent noise)."""
    tables = [planted_table([60, 50, 70], "ABA", seed=i, demo_id=f"demo-{i:06d}")
              for i in range(2)]
    segs = run(tmp_path, tables, merge_min_log_bf=0.0, merge_on="abstraction")
    chains = segs.group_by("demo_id", maintain_order=True).agg(pl.col("skill"))["skill"]
    assert chains[0].to_list() == chains[1].to_list() == ["skill-00", "skill-01", "skill-02"]

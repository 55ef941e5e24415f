"""A recorded log rewritten as a rosbag2 bag by rosbags' own Writer featurizes to the same table.

The seed-0 demonstration (recorded once per suite) as a bag with mcap storage, with sqlite3
storage, split into two storage files (one demonstration, not two), and without the sas_pipe
metadata (a foreign bag: its start is its first message, which is the recording's start).
"""

from __future__ import annotations

import polars as pl
import pytest

from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.featurize.stage import featurize_log, program_specs
from sas_pipe.logs import open_log
from sas_pipe.programs.registry import all_programs
from tests.logs.bags import rewrite_as_bag

DEMO = "demo-000000"


def _table(log, out):
    featurize_log(log, out, dict(FeaturizeConfig().topics), program_specs(all_programs()))
    return pl.read_parquet(out)


@pytest.fixture(scope="module")
def original(recorded_logs, tmp_path_factory):
    return _table(recorded_logs / f"{DEMO}.mcap",
                  tmp_path_factory.mktemp("orig") / f"{DEMO}.parquet")


@pytest.mark.parametrize("storage,parts,metadata", [
    ("mcap", 1, True), ("sqlite3", 1, True), ("mcap", 2, True), ("sqlite3", 2, False)])
def test_bag_featurizes_to_the_original_table(recorded_logs, original, tmp_path, storage, parts,
                                              metadata):
    bag = rewrite_as_bag(recorded_logs / f"{DEMO}.mcap", tmp_path / "bags" / DEMO, storage,
                         parts, metadata)
    stored = sorted(p.suffix for p in bag.iterdir() if p.name != "metadata.yaml")
    assert stored == [".mcap" if storage == "mcap" else ".db3"] * parts
    with open_log(bag) as log, open_log(recorded_logs / f"{DEMO}.mcap") as orig:
        assert log.counts == orig.counts and log.start_ns == orig.start_ns
        assert bool(log.metadata) is metadata
    table = _table(bag, tmp_path / "t.parquet")
    assert table.height == original.height > 700
    assert table.equals(original)

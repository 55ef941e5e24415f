"""featurize still writes exactly the table the code before the speed-ups wrote.

tests/abstractions/data/reference_seed0.mcap is windows of a recorded seed-0 demonstration (the
six topics featurize reads; the handle coming into view, every segment change, the doorway);
reference_seed0.parquet is the table featurize wrote for it at commit 8767a31, before the
speed-ups of issue 14 (data/make_reference.py says how both were made). Every value must be the
same float, every null a null: the speed-ups may change how, never what.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import polars as pl
import pyarrow.parquet as pq

from sas_pipe.constants import RANGES_METADATA_KEY
from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.featurize.stage import featurize_log, program_specs
from sas_pipe.programs.registry import all_programs

DATA = Path(__file__).with_name("data")


def test_the_table_is_the_one_the_code_before_the_speed_ups_wrote(tmp_path):
    log = shutil.copy(DATA / "reference_seed0.mcap", tmp_path / "reference_seed0.mcap")
    out = tmp_path / "reference_seed0.parquet"
    summary = featurize_log(Path(log), out, dict(FeaturizeConfig().topics),
                            program_specs(all_programs()))
    assert summary["status"] == "written"
    want = pl.read_parquet(DATA / "reference_seed0.parquet")
    got = pl.read_parquet(out)
    # the reference log predates the phase labels (its Segment messages have no phase): the
    # table has the columns, null throughout, and is otherwise the reference
    assert got["phase"].null_count() == got["phase_index"].null_count() == got.height
    got = got.drop("phase", "phase_index")
    assert got.schema == want.schema
    assert got.height == want.height == 164
    for column in want.columns:  # column by column, so a failure names the column
        assert got[column].equals(want[column], check_names=True), column
    assert got.equals(want)
    meta = {k.decode(): v.decode() for k, v in pq.read_metadata(out).metadata.items()}
    old = {k.decode(): v.decode()
           for k, v in pq.read_metadata(DATA / "reference_seed0.parquet").metadata.items()}
    assert json.loads(meta[RANGES_METADATA_KEY]) == json.loads(old[RANGES_METADATA_KEY])


def test_the_reference_log_exercises_every_kind_of_value():
    """The check above means something only if the log has blobs seen and not seen, the sonar
    hole acquired and lost, and commands that change."""
    want = pl.read_parquet(DATA / "reference_seed0.parquet")
    for column in ("s.blob.handle.x", "s.blob.door.x", "s.sonar_hole.angle_center",
                   "s.blob_distance.door_handle.dx"):
        assert 0 < want[column].null_count() < want.height, column
    assert want["segment"].n_unique() == 6
    for column in ("a.navigation.speed", "a.arm.q1", "a.arm.gripper"):
        assert (want[column] != 0).sum() > 0, column


def test_a_log_of_the_older_segment_type_reads_the_same_without_its_indexes(tmp_path):
    """The reference log's Segment messages have no phase (an older sas_pipe_msgs type): read
    front to back (no message indexes, no summary) they decode by their own schema record as
    they do through the indexes."""
    from tests.logs.mcap_variants import VARIANTS, rewrite

    variant = next(v for v in VARIANTS if v.name == "no-summary")
    tables = {}
    for name, log in (("indexed", DATA / "reference_seed0.mcap"),
                      ("scanned", tmp_path / "scanned" / "reference_seed0.mcap")):
        if name == "scanned":
            log.parent.mkdir()
            rewrite(DATA / "reference_seed0.mcap", log, variant)
        out = tmp_path / f"{name}.parquet"
        summary = featurize_log(Path(log), out, dict(FeaturizeConfig().topics),
                                program_specs(all_programs()))
        assert summary["status"] == "written"
        tables[name] = pl.read_parquet(out)
    assert tables["scanned"].equals(tables["indexed"])
    assert tables["scanned"]["phase"].null_count() == tables["scanned"].height == 164

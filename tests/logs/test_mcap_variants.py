"""Every valid MCAP layout of a recorded log is read in full.

The seed-0 demonstration (recorded once per suite) rewritten by the mcap library's own Writer
(`mcap_variants.py`): zstd, lz4 and uncompressed chunks; unchunked; with and without a
summary; without message, chunk, metadata or attachment indexes, without statistics, without
the channels in the summary; messages topic by topic (out of log-time order). Each variant
featurizes to the original's table, and its metadata, attachments, counts and start are the
original's. The first test checks that the variants are what their names say and cover every
kind.
"""

from __future__ import annotations

import hashlib

import polars as pl
import pytest
from mcap.writer import CompressionType

from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.featurize.stage import featurize_log, program_specs
from sas_pipe.logs import open_log
from sas_pipe.programs.registry import all_programs
from tests.logs.mcap_variants import VARIANTS, describe, rewrite

DEMO = "demo-000000"
BY_NAME = {v.name: v for v in VARIANTS}


def _table(log, out):
    featurize_log(log, out, dict(FeaturizeConfig().topics), program_specs(all_programs()))
    return pl.read_parquet(out)


def _what_it_says(path):
    with open_log(path) as log:
        attachments = {k: hashlib.sha256(v).hexdigest() for k, v in log.attachments().items()}
        return {"counts": log.counts, "topics": log.topics, "metadata": log.metadata,
                "start_ns": log.start_ns, "attachments": attachments}


@pytest.fixture(scope="module")
def original(recorded_logs, tmp_path_factory):
    src = recorded_logs / f"{DEMO}.mcap"
    said = _what_it_says(src)
    assert said["metadata"] and len(said["attachments"]) > 5   # models and saved start states
    return _table(src, tmp_path_factory.mktemp("orig") / f"{DEMO}.parquet"), said


@pytest.fixture(scope="module")
def layouts(recorded_logs, tmp_path_factory):
    out = tmp_path_factory.mktemp("layouts")
    return {v.name: describe(rewrite(recorded_logs / f"{DEMO}.mcap", out / f"{v.name}.mcap", v))
            for v in VARIANTS}


def test_the_variants_are_what_they_say_and_cover_every_kind(layouts):
    full = layouts["zstd"]
    assert full["summary"] and full["statistics"] and full["message_indexes"] == full["chunks"]
    assert full["metadata_indexes"] and full["attachment_indexes"] and full["in_order"]
    for name, kind in (("zstd", "zstd"), ("lz4", "lz4"), ("uncompressed", "")):
        assert layouts[name]["compressions"] == {kind}
    assert layouts["small-chunks"]["chunks"] > 10
    assert layouts["no-message-index"]["message_indexes"] == 0
    assert layouts["no-message-index"]["chunk_indexes"] == layouts["no-message-index"]["chunks"]
    assert layouts["no-chunk-index"]["chunk_indexes"] == 0
    assert layouts["no-metadata-index"]["metadata_indexes"] == 0
    assert layouts["no-attachment-index"]["attachment_indexes"] == 0
    assert not layouts["no-statistics"]["statistics"]
    only = layouts["chunk-index-only-lz4"]
    assert only["compressions"] == {"lz4"} and not only["statistics"]
    assert only["chunk_indexes"] and not (only["message_indexes"] or only["metadata_indexes"]
                                          or only["attachment_indexes"])
    none = layouts["index-none"]
    assert none["statistics"] and not (none["chunk_indexes"] or none["metadata_indexes"]
                                       or none["attachment_indexes"])
    assert layouts["no-channels-in-summary"]["channels"] == 0
    for name in ("no-summary", "no-summary-uncompressed", "unchunked-no-summary",
                 "by-topic-no-summary"):
        assert not layouts[name]["summary"], name
    for name in ("unchunked", "unchunked-no-summary", "by-topic-unchunked"):
        assert layouts[name]["chunks"] == 0 and layouts[name]["unchunked_messages"], name
    for name in ("by-topic-unchunked", "by-topic-no-message-index", "by-topic-no-summary"):
        assert not layouts[name]["in_order"], name
    assert {c for v in VARIANTS for c in [v.writer.get("compression", CompressionType.ZSTD)]} \
        == set(CompressionType)


@pytest.mark.parametrize("name", list(BY_NAME))
def test_every_variant_featurizes_to_the_original_table(recorded_logs, original, tmp_path, name):
    table, said = original
    path = rewrite(recorded_logs / f"{DEMO}.mcap", tmp_path / f"{DEMO}.mcap", BY_NAME[name])
    assert _what_it_says(path) == said
    got = _table(path, tmp_path / f"{DEMO}.parquet")
    assert got.height == table.height > 700
    assert got.equals(table)

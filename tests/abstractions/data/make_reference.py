"""How reference_seed0.mcap and reference_seed0.parquet were made (run once, by hand).

    python tests/abstractions/data/make_reference.py /work/runs/final/logs/demo-000000.mcap

The log: windows of a recorded default demonstration (seed 0 of /work/runs/final, the world of
15 Dec 2026), only the six topics featurize reads, every message of those topics whose time
since the log's start falls in a window, with its bytes, times, channel metadata and the
sas_pipe metadata record unchanged. The windows cover the start at rest, the handle coming into
view, every segment change and the doorway, where the sonar hole is acquired and tracked.

The table: what featurize wrote for that log at commit 8767a31 (before the speed-ups of issue
14), with every registered program; test_reference_table.py checks that featurize still
writes exactly it.
"""

from __future__ import annotations

import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

HERE = Path(__file__).resolve().parent
LOG = HERE / "reference_seed0.mcap"
TABLE = HERE / "reference_seed0.parquet"
# control-step windows [lo, hi] of seed 0 (810 steps at 20 Hz; segments start at 313 grasp,
# 414 turn, 481 reposition, 582 push, 700 traverse)
STEP_WINDOWS = ((0, 14), (170, 184), (305, 320), (408, 420), (475, 490), (578, 590),
                (660, 720), (795, 809))
STEP_S = 0.05
TOPICS = ("/spangle/segment", "/spangle/joint_states", "/spangle/sonar",
          "/spangle/camera/left/image/compressed", "/spangle/cmd_vel", "/spangle/arm/command")


def cut(src: Path, dest: Path) -> None:
    with src.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        meta = {r.name: dict(r.metadata) for r in reader.iter_metadata()}
        start = int(meta["sas_pipe"]["start_time_ns"])
        windows = [(start + round(lo * STEP_S * 1e9), start + round((hi + 1) * STEP_S * 1e9))
                   for lo, hi in STEP_WINDOWS]
        with dest.open("wb") as out:
            writer = Writer(out, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
            writer.start(profile=reader.get_header().profile, library="make_reference.py")
            schema_ids, channel_ids = {}, {}
            for cid, ch in sorted(summary.channels.items()):
                if ch.topic not in TOPICS:
                    continue
                sc = summary.schemas[ch.schema_id]
                if sc.id not in schema_ids:
                    schema_ids[sc.id] = writer.register_schema(sc.name, sc.encoding, sc.data)
                channel_ids[cid] = writer.register_channel(ch.topic, ch.message_encoding,
                                                           schema_ids[sc.id], ch.metadata)
            for _, channel, message in reader.iter_messages(topics=list(TOPICS)):
                if any(lo <= message.log_time < hi for lo, hi in windows):
                    writer.add_message(channel_ids[channel.id], message.log_time, message.data,
                                       message.publish_time, message.sequence)
            for name, record in meta.items():
                writer.add_metadata(name, record)
            writer.finish()


if __name__ == "__main__":
    cut(Path(sys.argv[1]), LOG)
    print(f"wrote {LOG} ({LOG.stat().st_size} bytes); now write {TABLE.name} with featurize at "
          "the revision named above")

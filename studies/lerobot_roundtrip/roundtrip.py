"""The LeRobot round trip on recorded demonstrations: featurize the logs, export them as a
LeRobot dataset, featurize the dataset, select on both; the tables and the selections compared.

    python studies/lerobot_roundtrip/roundtrip.py RUN WORK [--segments recorded|phases] [--video]

RUN is read only (its logs are copied into WORK/orig/logs/); WORK/dataset is the dataset, which
check_independent.py then checks. Public API only. Exit 0 when the tables and selections are
equal.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

import polars as pl

from sas_pipe.export import ExportConfig, export
from sas_pipe.featurize import featurize
from sas_pipe.select import SelectConfig, select


def timed(label: str, fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    print(f"{label}: {time.perf_counter() - t0:.1f} s")
    return out


def tables(run: Path) -> dict[str, pl.DataFrame]:
    return {p.name: pl.read_parquet(p) for p in sorted((run / "features").glob("*.parquet"))}


def same(a: dict[str, pl.DataFrame], b: dict[str, pl.DataFrame], what: str) -> bool:
    equal = list(a) == list(b) and all(a[k].equals(b[k], null_equal=True) for k in a)
    print(f"{what}: {len(b)} vs the logs' {len(a)}, "
          f"{'equal in every cell' if equal else 'DIFFERENT'}")
    return equal


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", type=Path)
    ap.add_argument("work", type=Path)
    ap.add_argument("--segments", default="recorded")
    ap.add_argument("--video", action="store_true",
                    help="also export with --video (WORK/video) and featurize that")
    args = ap.parse_args()
    orig, back, dataset = args.work / "orig", args.work / "back", args.work / "dataset"
    if args.work.exists():
        shutil.rmtree(args.work)
    (orig / "logs").mkdir(parents=True)
    back.mkdir()
    for log in sorted((args.run / "logs").glob("*.mcap")):
        shutil.copy2(log, orig / "logs" / log.name)
    timed("featurize the logs", featurize, orig)
    summary = timed("export", export, orig, dataset)
    print(summary.line())
    size = sum(p.stat().st_size for p in dataset.rglob("*") if p.is_file())
    logs = sum(p.stat().st_size for p in (orig / "logs").iterdir())
    print(f"dataset {size / 1e6:.1f} MB for {logs / 1e6:.1f} MB of logs")
    timed("featurize the dataset", featurize, back, logs=[dataset])
    a = tables(orig)
    b = tables(back)
    same_tables = same(a, b, "feature tables from the dataset")
    if args.video:
        video, vback = args.work / "video", args.work / "video_back"
        vback.mkdir()
        timed("export --video", export, orig, video, ExportConfig(video=True))
        size = sum(p.stat().st_size for p in video.rglob("*") if p.is_file())
        print(f"video dataset {size / 1e6:.1f} MB")
        timed("featurize the video dataset", featurize, vback, logs=[video])
        same_tables = same(a, tables(vback), "feature tables from the video dataset") and (
            same_tables)
    cfg = SelectConfig(segments=args.segments)
    sa = timed("select on the logs' tables", select, orig, cfg).selection
    sb = timed("select on the dataset's tables", select, back, cfg).selection
    same_selection = sa.equals(sb, null_equal=True)
    print(f"selection.parquet: {sa.height} rows, "
          f"{'equal in every cell' if same_selection else 'DIFFERENT'}")
    chosen = sa.filter(pl.col("selected")).select("segment", "abstraction")
    print("chosen:", ", ".join(f"{s}: {x}" for s, x in chosen.iter_rows()))
    return 0 if same_tables and same_selection else 1


if __name__ == "__main__":
    sys.exit(main())

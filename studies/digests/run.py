"""What the content digests cost: SHA-256 of every log and feature table of a run, beside the
up-to-date featurize that now hashes the logs instead of comparing their sizes and times.

    python studies/digests/run.py RUN [--repeats 5]

Only reads RUN (hashes its files; the featurize it times is of a copy under a temp folder, so
RUN is never written). Prints per-file medians and MB/s, and the wall time of an up-to-date
`featurize` on that copy (every table current: the logs are opened, hashed and compared with
their tables' provenance, nothing replayed).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

from sas_pipe.digests import file_digest
from sas_pipe.featurize import featurize


def time_hashes(paths: list[Path], repeats: int) -> tuple[float, float]:
    """(median seconds per file over the best of `repeats`, MB/s)."""
    per_file = []
    for p in paths:
        best = min(_once(p) for _ in range(repeats))
        per_file.append(best)
    total_mb = sum(p.stat().st_size for p in paths) / 1e6
    return statistics.median(per_file), total_mb / sum(per_file)


def _once(path: Path) -> float:
    t0 = time.perf_counter()
    file_digest(path)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    logs = sorted((args.run / "logs").glob("*.mcap"))
    tables = sorted((args.run / "features").glob("*.parquet"))
    for name, paths in (("logs", logs), ("feature tables", tables)):
        if paths:
            med, rate = time_hashes(paths, args.repeats)
            size = statistics.median(p.stat().st_size for p in paths) / 1e6
            print(f"{name}: {len(paths)} files, median {size:.2f} MB, SHA-256 median "
                  f"{1e3 * med:.2f} ms per file, {rate:.0f} MB/s")
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "run"
        shutil.copytree(args.run / "logs", copy / "logs")
        featurize(copy)                    # writes every table
        t0 = time.perf_counter()
        summary = featurize(copy)          # every table up to date: the digest check only
        print(f"featurize with every table up to date ({summary.up_to_date} logs): "
              f"{time.perf_counter() - t0:.2f} s wall")


if __name__ == "__main__":
    main()

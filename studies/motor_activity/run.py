"""How much each motor program drives in each segment: the measurement behind select's
`motor_active_frac` (the eligibility threshold).

    python studies/motor_activity/run.py RUN_DIR [--threshold 0.02]

For every segment and motor program of the feature tables in RUN/features: select's activity
(sas_pipe.fitting.demo.motor_activity: the largest, over the program's command levels m, of
their root mean square over the segment divided by the largest magnitude the level's declared
range allows), over all demonstrations pooled as select computes it, and the smallest and
largest value of the same quantity per demonstration; the variable that sets it; and whether
the pooled value is above the threshold (eligible).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import polars as pl

from sas_pipe.artifacts.features import read_spec
from sas_pipe.constants import FEATURES_DIR, MOTOR_PREFIX
from sas_pipe.fitting.demo import Moments, motor_activity
from sas_pipe.robot.spangle.constants import SEGMENTS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--threshold", type=float, default=0.02)
    args = ap.parse_args()
    paths = sorted((args.run_dir / FEATURES_DIR).glob("*.parquet"))
    ranges = read_spec(paths[0]).range_map
    levels = [c for c in ranges if c.startswith(MOTOR_PREFIX)]
    programs: dict[str, list[str]] = {}
    for c in levels:
        programs.setdefault(c.split(".")[1], []).append(c)
    pooled: dict[tuple[str, str], Moments] = {}
    per_demo: dict[tuple[str, str], list[float]] = {}
    for path in paths:
        df = pl.read_parquet(path, columns=["segment", *levels])
        mine: dict[tuple[str, str], Moments] = {}
        for seg in df["segment"].unique().to_list():
            rows = df.filter(pl.col("segment") == seg)
            for c in levels:
                m = Moments.of(rows[c].to_numpy())
                mine[(seg, c)] = m
                pooled.setdefault((seg, c), Moments()).add(Moments.of(rows[c].to_numpy()))
        for seg in df["segment"].unique().to_list():
            for prog, cols in programs.items():
                per_demo.setdefault((seg, prog), []).append(
                    motor_activity(mine, seg, tuple(cols), ranges))
    print(f"{len(paths)} demonstrations; threshold {args.threshold}")
    print("segment     program      pooled  per-demo min..max  set by           eligible")
    for seg in SEGMENTS:
        for prog, cols in programs.items():
            if (seg, prog) not in per_demo:
                continue
            act = motor_activity(pooled, seg, tuple(cols), ranges)
            by = max(cols, key=lambda c: motor_activity(pooled, seg, (c,), ranges))
            lo, hi = min(per_demo[(seg, prog)]), max(per_demo[(seg, prog)])
            print(f"{seg:11s} {prog:12s} {act:7.4f}  {lo:7.4f}..{hi:7.4f}    {by:16s} "
                  f"{'yes' if act > args.threshold else 'no'}")


if __name__ == "__main__":
    main()

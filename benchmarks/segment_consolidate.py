"""Consolidation (sas_pipe.segment.consolidate) applied after the fact to a run's segments, at
several settings, scored against the recorded labels (docs/segment.md, "Why").

    python benchmarks/segment_consolidate.py RUN [--setting JSON] [--case return:25 ...]

RUN/segmentation/segments.parquet must have been made without consolidation, with the settings
--setting gives (e.g. '{"min_segment_steps": 20}'); each case merges adjacent segments of every
demonstration as `segment --consolidate PART --consolidate-min-log-bf T` would (the search's
output is the same, so only the merge is redone) and prints recall and precision within +-5
steps, and how many of each recorded boundary are found.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import importlib.util
import json

import numpy as np
import polars as pl

from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.consolidate import merge_adjacent
from sas_pipe.segment.tables import build_plan, load_demo, returns
from sas_pipe.segment.viterbi import FoundSegment

_spec = importlib.util.spec_from_file_location("segment_bench",
                                               Path(__file__).with_name("segment.py"))
_bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_bench)

CASES = ["return:0", "return:25", "return:50", "return:100", "total:50", "total:100",
         "total:200"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--setting", type=json.loads, default={})
    ap.add_argument("--case", action="append", default=None, metavar="PART:THRESHOLD")
    ap.add_argument("--tolerance", type=int, default=5)
    args = ap.parse_args()
    cases = [(c.split(":")[0], float(c.split(":")[1])) for c in args.case or CASES]
    cfg = SegmentConfig(**args.setting)
    seg = pl.read_parquet(args.run / "segmentation" / "segments.parquet")
    paths = sorted((args.run / "features").glob("*.parquet"))
    plan = build_plan(paths[0], cfg)
    totals = {c: [0, 0, 0, {}] for c in cases}
    for p in paths:
        d = load_demo(p, plan, cfg)
        R = returns(d.reward)
        s0 = int(d.steps[0])
        lab = pl.read_parquet(p, columns=["step", "segment_index", "segment"]).sort("step")
        names = lab["segment"].to_numpy()
        cut = [int(c) for c in np.flatnonzero(np.diff(lab["segment_index"].to_numpy())) + 1]
        truth = [int(lab["step"][c]) for c in cut]
        mine = seg.filter(pl.col("demo_id") == d.demo_id).sort("start_step")
        found = [FoundSegment(a - s0, b - s0, 0, 0.0)
                 for a, b in zip(mine["start_step"], mine["end_step"])]
        for c in cases:
            det = [s.start + s0 for s in merge_adjacent(d, R, found, cfg.changepoints, *c)][1:]
            err, _ = _bench.match(truth, det, args.tolerance)
            t = totals[c]
            t[0] += sum(e is not None for e in err)
            t[1] += len(det)
            t[2] += len(truth)
            for k, e in enumerate(err):
                key = f"{names[cut[k] - 1]}->{names[cut[k]]}"
                t[3][key] = t[3].get(key, 0) + (e is not None)
        print(f"{d.demo_id} done", file=sys.stderr, flush=True)
    print("| consolidate | min log BF | recall | precision | found per boundary |")
    print("| --- | ---: | --- | --- | --- |")
    for (part, thr), (f, n, t, per) in totals.items():
        print(f"| {part} | {thr:g} | {f}/{t} = {f / t:.0%} | {f}/{n} = {f / max(n, 1):.0%} | "
              f"{', '.join(str(v) for v in per.values())} |")


if __name__ == "__main__":
    main()

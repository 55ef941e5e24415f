"""The driving-set penalty, measured (docs/segment.md, "Extension: a penalty on the driving set").

    python benchmarks/segment_driver.py RUN --conditions FILE [--unit program|column]
    python benchmarks/segment_driver.py RUN --conditions FILE --phases      # the demonstrator's
    python benchmarks/segment_driver.py --cost TABLE    # CPU of the search with and without it

RUN: a segmented run whose RUN/features carry the recorded labels (used here only to score);
FILE: benchmarks/world_conditions.py's output for the same demonstrations.

Default: every detected changepoint of RUN/segmentation/segments.parquet by its kind (within
+-5 steps of a recorded boundary; else of one of the demonstrator's phase changes; else
neither, by the recorded segment it falls in) and by whether the detected segments on either
side have the same driving set (the set the penalty compares: the programs, or single
command levels, whose root mean square level over the segment, over max(|lo|, |hi|) of the
declared range, exceeds driver_active_frac; sas_pipe.segment.viterbi.driver_signatures), and
for the changes of set, which groups flip. A changepoint whose two sides have the same set is
one the penalty can remove; one between different sets it cannot.

Also (not with --phases) every group that flips at a changepoint (drives on one side, not on
the other), by whether the changepoint is a recorded boundary and whether the flip is marginal:
the driving side's RMS below 1.5 x the threshold or the idle side's above 2/3 of it, i.e.
a boundary placed where a level just crosses the threshold.

--phases: the same for the demonstrator's own chain (the log cut at every recorded boundary
and every phase change): which of its boundaries would be changes of driving set, i.e. what
the penalty can keep and what it can remove if the search cut where the demonstrator switches.
"""

from __future__ import annotations

import sys
from pathlib import Path

# benchmarks/select.py would shadow the standard library's `select`.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import importlib.util
from collections import Counter

import numpy as np
import polars as pl

from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.tables import build_plan, load_demo
from sas_pipe.segment.viterbi import driver_signatures

TOLERANCE = 5


def _phase_changes(conditions: Path) -> dict[str, list[tuple[int, str]]]:
    spec = importlib.util.spec_from_file_location(
        "segment_strength", Path(__file__).with_name("segment_strength.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.phase_changes(conditions)


def signature(levels: np.ndarray, start: int, end: int, groups, frac: float) -> int:
    L = levels[start:end + 1]
    return int(driver_signatures((L * L).sum(axis=0)[None], np.array([end - start + 1.0]),
                                 groups, frac)[0])


def names_of(mask: int, labels: list[str]) -> str:
    return "+".join(n for i, n in enumerate(labels) if mask >> i & 1) or "none"


def cost(table: Path) -> None:
    """CPU seconds of the search on one table: without the penalty, and with it (programs and
    columns, 200 nats)."""
    import time

    from sas_pipe.segment.stage import search
    from sas_pipe.segment.tables import returns

    base = SegmentConfig()
    d = load_demo(table, build_plan(table, base), base)
    R = returns(d.reward)
    for cfg in (base, SegmentConfig(driver_penalty=200.0),
                SegmentConfig(driver_penalty=200.0, driver_unit="column")):
        t0 = time.process_time()
        found = search(d, R, cfg)
        print(f"{table.name}, {d.T} steps, driver_penalty {cfg.driver_penalty:g} "
              f"({cfg.driver_unit}): {time.process_time() - t0:.2f} s CPU, "
              f"{len(found)} segments", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, nargs="?")
    ap.add_argument("--conditions", type=Path)
    ap.add_argument("--cost", type=Path, default=None, metavar="TABLE")
    ap.add_argument("--unit", choices=("program", "column"), default="program")
    ap.add_argument("--active-frac", type=float, default=SegmentConfig.driver_active_frac)
    ap.add_argument("--phases", action="store_true")
    args = ap.parse_args()
    if args.cost is not None:
        cost(args.cost)
        return
    if args.run is None or args.conditions is None:
        ap.error("RUN and --conditions are needed (or --cost TABLE)")
    phases = _phase_changes(args.conditions)
    cfg = SegmentConfig()
    files = sorted((args.run / "features").glob("*.parquet"))
    plan = build_plan(files[0], cfg)
    programs = list(dict.fromkeys(m.motor for m in plan.models))
    labels = (programs if args.unit == "program"
              else [c.removeprefix("m.") for c in plan.motor_columns])
    seg = None if args.phases else pl.read_parquet(
        args.run / "segmentation" / "segments.parquet")
    kinds, flips, sets, margin = Counter(), Counter(), Counter(), Counter()
    frac = args.active_frac
    for f in files:
        d = load_demo(f, plan, cfg)
        groups = d.driver_groups(args.unit)
        lab = pl.read_parquet(f, columns=["step", "segment"]).sort("step")["segment"].to_numpy()
        first = int(d.steps[0])
        recorded = [int(i) for i in np.flatnonzero(lab[1:] != lab[:-1]) + 1]
        ph = {s - first: name for s, name in phases.get(d.demo_id, [])}
        if d.demo_id not in phases:
            raise SystemExit(f"error: {args.conditions}: no phase changes for {d.demo_id}")
        if args.phases:
            cuts = sorted(set(recorded) | set(ph))
            starts = [0] + cuts
            ends = [c - 1 for c in cuts] + [d.T - 1]
            names = [ph.get(s, f"{lab[s]}:first") if s in ph else f"{lab[s]}:first"
                     for s in starts]
            names = [f"{lab[s]}:{n.split('->')[-1]}" if s in ph else n
                     for s, n in zip(starts, names)]
        else:
            g = seg.filter(pl.col("demo_id") == d.demo_id).sort("start_step")
            starts = [s - first for s in g["start_step"].to_list()]
            ends = [e - first for e in g["end_step"].to_list()]
            names = None
        sig = [signature(d.levels, s, e, groups, frac) for s, e in zip(starts, ends)]
        rms = [np.sqrt((d.levels[s:e + 1] ** 2).mean(axis=0)) for s, e in zip(starts, ends)]
        level = [[float(r[c].max()) for c in groups] for r in rms]
        if args.phases:
            for n, s in zip(names, sig):
                sets[(n, names_of(s, labels))] += 1
        for i in range(1, len(starts)):
            b = starts[i]
            if args.phases:
                kind = ("recorded " if b in recorded else "phase ") + f"{names[i - 1]}|{names[i]}"
            elif min(abs(b - r) for r in recorded) <= TOLERANCE:
                kind = "recorded"
            elif ph and min(abs(b - p) for p in ph) <= TOLERANCE:
                kind = f"phase change in {lab[b]}"
            else:
                kind = f"neither, in {lab[b]}"
            same = sig[i - 1] == sig[i]
            for gi in range(len(groups)):
                x, y = level[i - 1][gi], level[i][gi]
                if (x > frac) != (y > frac):
                    marginal = max(x, y) < 1.5 * frac or min(x, y) > frac / 1.5
                    margin[("recorded" if kind.startswith("recorded") else "other",
                            "marginal" if marginal else "clear")] += 1
            kinds[(kind, "same set" if same else "other set")] += 1
            if not same and not kind.startswith("recorded"):
                flips[(kind, names_of(sig[i - 1] ^ sig[i], labels))] += 1
    what = "the demonstrator's chain" if args.phases else str(args.run)
    print(f"{what}: changepoints by kind and driving sets either side ({args.unit}s, "
          f"active above {args.active_frac:g}):")
    for (kind, same), n in sorted(kinds.items()):
        print(f"  {kind:55s} {same:10s} {n}")
    tot = Counter()
    for (kind, same), n in kinds.items():
        tot[("recorded" if kind.startswith("recorded") else "other", same)] += n
    print(f"  total: recorded {tot[('recorded', 'same set')]} same / "
          f"{tot[('recorded', 'other set')]} other; the rest {tot[('other', 'same set')]} same / "
          f"{tot[('other', 'other set')]} other")
    if args.phases:
        print("driving set of each phase (phase: set: demonstrations):")
        for (n, s), c in sorted(sets.items()):
            print(f"  {n:28s} {s:40s} {c}")
    else:
        print("group flips at the changepoints: " + ", ".join(
            f"{k} {m} {n}" for (k, m), n in sorted(margin.items())))
        print("the groups that flip at a change of set, off the recorded boundaries:")
        for (kind, x), n in sorted(flips.items()):
            print(f"  {kind:40s} {x:50s} {n}")


if __name__ == "__main__":
    main()

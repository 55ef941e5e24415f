"""The same-program changepoint penalty, measured (docs/segment.md, "Same-program penalty on the
default world").

    python benchmarks/segment_program_penalty.py RUN [RUN ...]          # what the penalty moved
    python benchmarks/segment_program_penalty.py --cost TABLE           # CPU of the search

For every RUN (a segmented run whose RUN/features carry the recorded labels, used here only to
score): the changepoints by the motor programs of the models on either side (all, and the
unmatched ones: no recorded boundary within +-5 steps, by the recorded segment they fall in,
same program or not), and the detected segments whose model's program is not the one that drives
the recorded segment holding most of their steps (approach, push, traverse: navigation; grasp,
reposition: arm; turn: grasped_arm, the recorded structure of the default world's demonstrator);
and for every recorded boundary found (a detection within +-5 steps), the models on either side
of that detection and the length of the segment before it.

--relabel-cost: also, for every detected segment whose model's program is not the driver, the
log evidence it gives up against the best model of the driver on the same steps (the search's
own evidence, sas_pipe.segment.direct, with the run's settings from its manifest): the price of
explaining a stretch under another program's model, to set against the penalty it avoids.

--cost TABLE: CPU seconds of the search on one feature table at the defaults, the single-MAP
search (tests/segment/test_program_penalty.py's verbatim copy) against the per-program one at
penalties 0 and 50, and whether penalty 0 gives the same segments.
"""

from __future__ import annotations

import sys
from pathlib import Path

# benchmarks/select.py would shadow the standard library's `select`.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import time
from collections import Counter

import numpy as np
import polars as pl

from sas_pipe.abstractions.library import load_library

DRIVER = {"approach": "navigation", "grasp": "arm", "turn": "grasped_arm",
          "reposition": "arm", "push": "navigation", "traverse": "navigation"}
TOLERANCE = 5


def programs(library: Path | None = None) -> dict[str, str]:
    return {a.name: a.motor for a in load_library(library).abstractions}


def labels(features: Path) -> dict[str, np.ndarray]:
    """Each demonstration's recorded segment name per step (step order)."""
    out = {}
    for f in sorted(features.glob("*.parquet")):
        df = pl.read_parquet(f, columns=["demo_id", "step", "segment"]).sort("step")
        out[df["demo_id"][0]] = np.array(df["segment"].to_list())
    return out


def relabel_cost(run: Path, wrong_rows: list[dict]) -> None:
    import json

    from sas_pipe.segment.config import SegmentConfig
    from sas_pipe.segment.direct import stretch_evidence
    from sas_pipe.segment.tables import build_plan, load_demo, returns

    conf = json.loads((run / "manifest.json").read_text())["stages"]["segment"]["config"]
    conf = {k: v for k, v in conf.items() if k in SegmentConfig.__dataclass_fields__}
    conf["features_dir"] = None
    cfg = SegmentConfig(**conf)
    tables = {pl.read_parquet(f, columns=["demo_id"])["demo_id"][0]: f
              for f in sorted((run / "features").glob("*.parquet"))}
    plan = build_plan(next(iter(tables.values())), cfg)
    names = [m.name for m in plan.models]
    motor = [m.motor for m in plan.models]
    costs = []
    by_demo: dict[str, list[dict]] = {}
    for r in wrong_rows:
        by_demo.setdefault(r["demo_id"], []).append(r)
    for demo, rows in by_demo.items():
        d = load_demo(tables[demo], plan, cfg)
        R = returns(d.reward)
        first = int(d.steps[0])
        for r in rows:
            ev = stretch_evidence(d, R, r["start_step"] - first, r["end_step"] - first,
                                  cfg.changepoints).total
            mine = ev[names.index(r["abstraction"])]
            best = max(ev[q] for q in range(len(names)) if motor[q] == r["driver"])
            costs.append(mine - best)
    c = np.asarray(costs)
    print(f"  evidence of the chosen model minus the driver's best model, nats: median "
          f"{np.median(c):.0f}, p10 {np.percentile(c, 10):.0f}, p90 {np.percentile(c, 90):.0f}, "
          f"min {c.min():.0f}, max {c.max():.0f} (n = {len(c)})")


def describe(run: Path, prog: dict[str, str], with_cost: bool = False) -> None:
    lab = labels(run / "features")
    seg = pl.read_parquet(run / "segmentation" / "segments.parquet").sort(
        "demo_id", "segment_index")
    pairs, unmatched, inside, wrong = Counter(), Counter(), Counter(), Counter()
    at: dict[str, Counter] = {}
    before: dict[str, list[int]] = {}
    wrong_steps = 0
    wrong_rows = []
    for (demo,), g in seg.partition_by("demo_id", as_dict=True).items():
        names = lab[demo]
        bounds = np.flatnonzero(names[1:] != names[:-1]) + 1
        models, starts = g["abstraction"].to_list(), g["start_step"].to_list()
        for b in bounds:
            i = int(np.argmin(np.abs(np.asarray(starts) - b)))
            if i and abs(starts[i] - b) <= TOLERANCE:
                kind = f"{names[b - 1]}->{names[b]}"
                at.setdefault(kind, Counter())[(models[i - 1], models[i])] += 1
                before.setdefault(kind, []).append(starts[i] - starts[i - 1])
        for i in range(1, len(models)):
            a, b = prog[models[i - 1]], prog[models[i]]
            pairs[f"{a}->{b}"] += 1
            if len(bounds) and np.min(np.abs(bounds - starts[i])) <= TOLERANCE:
                continue
            unmatched[f"{a}->{b}"] += 1
            inside[(str(names[starts[i]]), "same" if a == b else "other")] += 1
        for m, s, e in zip(models, starts, g["end_step"].to_list()):
            major = Counter(names[s:e + 1].tolist()).most_common(1)[0][0]
            if prog[m] != DRIVER.get(major, prog[m]):
                wrong[(str(major), prog[m])] += 1
                wrong_steps += e - s + 1
                wrong_rows.append({"demo_id": demo, "start_step": s, "end_step": e,
                                   "abstraction": m, "driver": DRIVER[major]})
    same = sum(v for k, v in pairs.items() if k.split("->")[0] == k.split("->")[1])
    u_same = sum(v for k, v in unmatched.items() if k.split("->")[0] == k.split("->")[1])
    print(f"{run}: {seg.height} segments; changepoints {sum(pairs.values())}, same program "
          f"{same}; unmatched {sum(unmatched.values())}, same program {u_same}")
    print(f"  unmatched by programs: {dict(unmatched.most_common())}")
    print(f"  unmatched by recorded segment: {dict(sorted(inside.items()))}")
    print(f"  segments explained by another program than their recorded segment's driver: "
          f"{sum(wrong.values())}/{seg.height} ({wrong_steps} steps): {dict(sorted(wrong.items()))}")
    for kind, c in at.items():
        print(f"  {kind} found {sum(c.values())}: models either side {dict(c.most_common())}; "
              f"segment before it {sorted(before[kind])} steps")
    if with_cost and wrong_rows:
        relabel_cost(run, wrong_rows)


def cost(table: Path) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # the tests' reference copy
    from sas_pipe.segment.config import SegmentConfig
    from sas_pipe.segment.tables import build_plan, load_demo, returns
    from sas_pipe.segment.viterbi import segment_demo
    from tests.segment.test_program_penalty import reference_single_map

    cfg = SegmentConfig()
    d = load_demo(table, build_plan(table, cfg), cfg)
    R = returns(d.reward)
    t0 = time.process_time()
    ref = reference_single_map(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own)
    print(f"{table.name}, {d.T} steps: single MAP {time.process_time() - t0:.2f} s CPU")
    for pen in (0.0, 50.0):
        c = SegmentConfig(same_program_penalty=pen)
        t0 = time.process_time()
        got = segment_demo(R, d.features, d.precisions, c.changepoints, d.motor, d.own, d.program)
        dt = time.process_time() - t0
        same = f", the same segments: {got == ref}" if pen == 0 else ""
        print(f"  per program, penalty {pen:g}: {dt:.2f} s CPU{same}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="*")
    ap.add_argument("--cost", type=Path, default=None, metavar="TABLE")
    ap.add_argument("--abstractions", type=Path, default=None)
    ap.add_argument("--relabel-cost", action="store_true")
    args = ap.parse_args()
    if args.cost is not None:
        cost(args.cost)
    prog = programs(args.abstractions)
    for run in args.runs:
        describe(run, prog, args.relabel_cost)


if __name__ == "__main__":
    main()

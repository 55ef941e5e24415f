"""How strongly the evidence asks for each detected changepoint, by kind of changepoint.

    python benchmarks/segment_strength.py RUN [--conditions FILE] [--demos N]
    python benchmarks/segment_strength.py RUN --conditions FILE --causes
    python benchmarks/segment_strength.py RUN --conditions FILE --split-at 'push->traverse'

For every detected boundary of RUN/segmentation/segments.parquet (made at the default settings
unless --setting says otherwise) it computes the log Bayes factor of the split: the evidence of
the two segments on either side, each under its own model, minus the best evidence of the two
taken as one segment (sas_pipe.segment.direct), split into its return and its motor parts. A
boundary is classed as `recorded` (within +-5 steps of a recorded segment boundary), `phase`
(within +-5 steps of one of the demonstrator's own phase changes inside a recorded segment, read
from FILE, the output of benchmarks/world_conditions.py) or `other`. If the recorded boundaries
were stronger than the others, a penalty on changepoints would keep them and drop the rest.

--causes (no evidence computed): every detected boundary that matches no recorded one, by what
lies within a few steps of it: one of the demonstrator's phase changes (+-5 steps, from FILE);
else the start or end of a clamped command (+-2 steps: a motor level m.* constant and non-zero
from one step to the next, the rate-limited or minimum-turn command of the demonstrator's
controllers, starting or stopping); else a neighbouring segment exactly min_segment_steps long
(the minimum decided the place); else nothing found. Each share is printed with the share of
all steps that the same rule marks (the baseline a detection at a random step would have).

--split-at BOUNDARY: for every demonstration, the log Bayes factor of the split at that recorded
boundary (of the stretch from the last recorded boundary or phase change before it to the next
recorded boundary), in total, return, motor and per motor column, with each fit's residual per
sample; against the split the search made nearest it (docs/segment.md, "push->traverse on the
default world"). --setting gives the evidence's settings (they need not be the run's).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import json
import re
from collections import defaultdict

import numpy as np
import polars as pl

from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.direct import stretch_evidence
from sas_pipe.segment.tables import build_plan, load_demo, returns


def split_strength(d, R: np.ndarray, start: int, cut: int, end: int,
                   cfg: SegmentConfig, motor_columns: tuple[str, ...] = ()) -> dict:
    """The log Bayes factor of splitting steps start..end (array indices, inclusive) into
    start..cut-1 and cut..end: each part under its best model (by total evidence) against the
    best single model for the whole, in total and in its return and motor parts, and per motor
    column (`col:<name>`, under the same three models). Also each fit's least-squares residual
    per sample of every motor column (`var_joint:<name>`, `var_before:`, `var_after:`)."""
    a = stretch_evidence(d, R, start, cut - 1, cfg.changepoints)
    b = stretch_evidence(d, R, cut, end, cfg.changepoints)
    j = stretch_evidence(d, R, start, end, cfg.changepoints)
    qa, qb, qj = (int(e.total.argmax()) for e in (a, b, j))
    out = {"total": a.total[qa] + b.total[qb] - j.total[qj],
           "return": a.ret[qa] + b.ret[qb] - j.ret[qj],
           "motor": a.motor[qa] + b.motor[qb] - j.motor[qj],
           "q_before": qa, "q_after": qb, "q_joint": qj}
    if a.motor_by_column is not None:
        cols = (a.motor_by_column[qa] + b.motor_by_column[qb] - j.motor_by_column[qj])
        for c, name in enumerate(motor_columns):
            out[f"col:{name}"] = float(cols[c])
            for tag, e, q in (("joint", j, qj), ("before", a, qa), ("after", b, qb)):
                out[f"var_{tag}:{name}"] = float(e.residual_var[q, 1 + c])
    return out


def split_at_recorded(run: Path, conditions: Path | None, boundary: str, cfg: SegmentConfig,
                      tol: int, demos: int | None) -> None:
    """For every demonstration, the split at the recorded boundary `boundary` ("push->traverse")
    of the stretch from the last change before it (a recorded boundary or one of the
    demonstrator's phase changes, FILE) to the next recorded boundary, against the split the
    search made instead: at the detection nearest the recorded boundary (outside +-tol), of its
    two detected neighbours. Medians over the demonstrations at the end."""
    seg = pl.read_parquet(run / "segmentation" / "segments.parquet")
    phases = phase_changes(conditions)
    paths = sorted((run / "features").glob("*.parquet"))[:demos]
    plan = build_plan(paths[0], cfg)
    rows = []
    for p in paths:
        d = load_demo(p, plan, cfg)
        R = returns(d.reward)
        s0 = int(d.steps[0])
        lab = pl.read_parquet(p, columns=["step", "segment_index", "segment"]).sort("step")
        idx, names = lab["segment_index"].to_numpy(), lab["segment"].to_list()
        cuts = [int(c) for c in np.flatnonzero(np.diff(idx)) + 1]
        truth = {f"{names[c - 1]}->{names[c]}": int(lab["step"][c]) for c in cuts}
        if boundary not in truth:
            raise SystemExit(f"error: {p}: no recorded boundary {boundary!r} "
                             f"(has {', '.join(truth)})")
        t = truth[boundary]
        before = [v for v in truth.values() if v < t]
        before += [st for st, _ in phases.get(d.demo_id, []) if st < t]
        after = [v for v in truth.values() if v > t]
        start = max(before, default=s0)
        end = min(after, default=int(d.steps[-1]) + 1) - 1
        rec = split_strength(d, R, start - s0, t - s0, end - s0, cfg, plan.motor_columns)
        row = {"demo_id": d.demo_id, "recorded": t, "stretch": f"{start}-{end}",
               "rec_total": rec["total"], "rec_return": rec["return"],
               "rec_motor": rec["motor"],
               "rec_models": "/".join(plan.models[rec[k]].name
                                      for k in ("q_before", "q_after", "q_joint"))}
        row.update({f"rec_{k}": v for k, v in rec.items() if k.startswith(("col:", "var_"))})
        mine = seg.filter(pl.col("demo_id") == d.demo_id).sort("start_step")
        spans = list(zip(mine["start_step"].to_list(), mine["end_step"].to_list()))
        far = [k for k in range(1, len(spans)) if abs(spans[k][0] - t) > tol]
        if far:
            k = min(far, key=lambda k: abs(spans[k][0] - t))
            det = split_strength(d, R, spans[k - 1][0] - s0, spans[k][0] - s0,
                                 spans[k][1] - s0, cfg, plan.motor_columns)
            row.update({"detected": spans[k][0], "det_total": det["total"],
                        "det_return": det["return"], "det_motor": det["motor"]})
            row.update({f"det_{k}": v for k, v in det.items() if k.startswith("col:")})
        rows.append(row)
        print(f"{d.demo_id}: done", file=sys.stderr, flush=True)
    df = pl.DataFrame(rows)
    cols = [c for c in df.columns if c.startswith("rec_col:")]
    show = ["demo_id", "recorded", "stretch", "rec_total", "rec_return", "rec_motor",
            "rec_models", "detected", "det_total", "det_return", "det_motor"]
    with pl.Config(tbl_rows=200, tbl_cols=30, tbl_width_chars=250,
                   tbl_hide_dataframe_shape=True, tbl_hide_column_data_types=True,
                   float_precision=0, fmt_str_lengths=80):
        print(f"the split at the recorded {boundary} (rec_*: of the stretch from the last change "
              "before it to the next recorded boundary; det_*: the detection nearest it, of its "
              "detected neighbours), log Bayes factors in nats:")
        print(df.select([c for c in show if c in df.columns]))
        print("the recorded split's motor part by column (nats):")
        print(df.select(["demo_id"] + cols))
    med = df.select(pl.exclude(pl.String).median())
    print("medians over the demonstrations:")
    for c in med.columns:
        if not c.startswith(("rec_var", "recorded", "detected")):
            print(f"  {c:32s} {med[c][0]:10.1f}")
    print("least-squares residual per sample of the motor columns at the recorded split, "
          "median (scaled units^2; joint fit / part before / part after):")
    for name in plan.motor_columns:
        v = [float(med[f"rec_var_{tag}:{name}"][0]) for tag in ("joint", "before", "after")]
        print(f"  {name:22s} {v[0]:.2e} / {v[1]:.2e} / {v[2]:.2e}")


def phase_lengths(conditions: Path) -> dict[str, list[int]]:
    """'segment:phase' -> its length (control steps) in each demonstration of FILE."""
    out: dict[str, list[int]] = defaultdict(list)
    prev = None
    for line in conditions.read_text().splitlines():
        if re.match(r"(demo-\d+) seed", line):
            prev = None
            continue
        m = re.match(r"\s+step\s+(\d+)\s+(\w+)\s+(\w+) -> (\w+)", line)
        if m:
            step = int(m.group(1))
            if prev is not None:
                out[f"{m.group(2)}:{m.group(3)}"].append(step - prev)
            prev = step
    return out


def phase_changes(conditions: Path | None) -> dict[str, list[tuple[int, str]]]:
    """demo_id -> [(first step of the new phase, 'segment:before->after')] (not segment ends)."""
    out: dict[str, list[tuple[int, str]]] = defaultdict(list)
    if conditions is None:
        return out
    demo = None
    for line in conditions.read_text().splitlines():
        m = re.match(r"(demo-\d+) seed", line)
        if m:
            demo = m.group(1)
            continue
        m = re.match(r"\s+step\s+(\d+)\s+(\w+)\s+(\w+) -> (\w+)", line)
        if m and demo and m.group(4) != "end":
            out[demo].append((int(m.group(1)) + 1, f"{m.group(2)}:{m.group(3)}->{m.group(4)}"))
    return out


def clamp_changes(path: Path) -> np.ndarray:
    """Steps where some motor level starts or stops being constant and non-zero."""
    df = pl.read_parquet(path).sort("step")
    meta = json.loads(pl.read_parquet_metadata(path)["sas_pipe.ranges"])
    cols = [c for c in df.columns if c.startswith("m.")]
    M = df.select(cols).to_numpy() / np.array([meta[c][1] - meta[c][0] for c in cols])
    flat = (np.abs(np.diff(M, axis=0)) < 1e-6) & (np.abs(M[1:]) > 1e-3)
    return df["step"].to_numpy()[np.flatnonzero((flat[1:] != flat[:-1]).any(axis=1)) + 2]


def _kind(f: int, k: int | None, phases: list[int], clamps: np.ndarray,
          spans: list[tuple[int, int]], min_steps: int, tol: int) -> str:
    """What lies near detected boundary f (the k-th; None: any step, for the baseline)."""
    if any(abs(f - s) <= tol for s in phases):
        return "phase change"
    if any(abs(f - c) <= 2 for c in clamps):
        return "clamped command starts/stops"
    if k is not None and min_steps in (spans[k - 1][1] - spans[k - 1][0] + 1,
                                       spans[k][1] - spans[k][0] + 1):
        return "next to a minimum-length segment"
    return "nothing found"


def causes(run: Path, conditions: Path, min_steps: int, tol: int) -> None:
    seg = pl.read_parquet(run / "segmentation" / "segments.parquet")
    phases = phase_changes(conditions)
    count: dict[str, int] = defaultdict(int)
    base: dict[str, int] = defaultdict(int)
    models: list[dict] = []   # the abstraction of each segment an unmatched detection starts
    per_phase: dict[str, int] = defaultdict(int)   # unmatched detections by nearest phase change
    for p in sorted((run / "features").glob("*.parquet")):
        lab = pl.read_parquet(p, columns=["demo_id", "step", "segment_index", "segment"]
                              ).sort("step")
        demo = str(lab["demo_id"][0])
        idx = lab["segment_index"].to_numpy()
        steps = lab["step"].to_numpy()
        truth = [int(steps[int(c)]) for c in np.flatnonzero(np.diff(idx)) + 1]
        mine = seg.filter(pl.col("demo_id") == demo).sort("start_step")
        spans = list(zip(mine["start_step"].to_list(), mine["end_step"].to_list()))
        clamps = clamp_changes(p)
        ph = [s for s, _ in phases.get(demo, [])]
        named = phases.get(demo, [])

        for k in range(1, len(spans)):
            f = spans[k][0]
            if all(abs(f - t) > tol for t in truth):
                count[_kind(f, k, ph, clamps, spans, min_steps, tol)] += 1
                count["all"] += 1
                near = sorted((abs(f - st), n) for st, n in named if abs(f - st) <= tol)
                if near:
                    per_phase[near[0][1]] += 1
                inside = str(lab["segment"][int(np.searchsorted(steps, f))])
                models.append({"inside": inside, "before": mine["abstraction"][k - 1],
                               "after": mine["abstraction"][k]})
        for f in steps:
            if all(abs(f - t) > tol for t in truth):
                base[_kind(int(f), None, ph, clamps, spans, min_steps, tol)] += 1
                base["all"] += 1
    print(f"unmatched detections by what lies near them ({count['all']}), against the share "
          f"of all steps off the recorded boundaries ({base['all']}) the same rule marks:")
    for k in ("phase change", "clamped command starts/stops",
              "next to a minimum-length segment", "nothing found"):
        b = ("   -" if k.startswith("next to") else   # a random step has no segments
             f"{base[k] / max(base['all'], 1):4.0%}")
        print(f"  {k:34s} {count[k]:4d} = {count[k] / max(count['all'], 1):4.0%}   "
              f"baseline {b}")
    print("unmatched detections within +-tolerance of each phase change (the nearest):",
          dict(sorted(per_phase.items())))
    if models:
        print("the abstractions on either side of the unmatched detections, per recorded segment "
              "(the three most frequent pairs):")
        df = pl.DataFrame(models)
        for (inside,), g in df.group_by(["inside"], maintain_order=True):
            top = g.group_by("before", "after").len().sort("len", descending=True).head(3)
            pairs = ", ".join(f"{a} -> {b} ({n})" for a, b, n in top.iter_rows())
            print(f"  {inside} ({g.height}): {pairs}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--conditions", type=Path, default=None)
    ap.add_argument("--demos", type=int, default=None, help="only the first N tables")
    ap.add_argument("--setting", type=json.loads, default={},
                    help="JSON SegmentConfig fields the run was made with")
    ap.add_argument("--tolerance", type=int, default=5)
    ap.add_argument("--causes", action="store_true", help="what lies near each unmatched "
                    "detection (needs --conditions)")
    ap.add_argument("--split-at", default=None, metavar="BOUNDARY",
                    help="the split at this recorded boundary (e.g. push->traverse) against the "
                    "one the search made nearby, per demonstration")
    args = ap.parse_args()
    cfg = SegmentConfig(**args.setting)
    if args.split_at is not None:
        split_at_recorded(args.run, args.conditions, args.split_at, cfg, args.tolerance,
                          args.demos)
        return
    if args.causes:
        if args.conditions is None:
            ap.error("--causes needs --conditions FILE (benchmarks/world_conditions.py's output)")
        causes(args.run, args.conditions, cfg.min_segment_steps, args.tolerance)
        print("the demonstrator's phases, min / median / max control steps (each from the "
              "transition before it; approach's first phase, drive, has none):")
        for k, v in phase_lengths(args.conditions).items():
            print(f"  {k:22s} {min(v)} / {int(np.median(v))} / {max(v)}")
        return
    seg = pl.read_parquet(args.run / "segmentation" / "segments.parquet")
    phases = phase_changes(args.conditions)
    paths = sorted((args.run / "features").glob("*.parquet"))[:args.demos]
    plan = build_plan(paths[0], cfg)
    rows = []
    for p in paths:
        d = load_demo(p, plan, cfg)
        R = returns(d.reward)
        lab = pl.read_parquet(p, columns=["step", "segment_index"]).sort("step")
        idx = lab["segment_index"].to_numpy()
        truth = [int(lab["step"][int(c)]) for c in np.flatnonzero(np.diff(idx)) + 1]
        mine = seg.filter(pl.col("demo_id") == d.demo_id).sort("start_step")
        spans = list(zip(mine["start_step"].to_list(), mine["end_step"].to_list()))
        s0 = int(d.steps[0])
        for k in range(1, len(spans)):
            bf = split_strength(d, R, spans[k - 1][0] - s0, spans[k][0] - s0, spans[k][1] - s0,
                                cfg)
            f = spans[k][0]
            kind = "other"
            if any(abs(f - t) <= args.tolerance for t in truth):
                kind = "recorded"
            else:
                near = [n for s, n in phases.get(d.demo_id, []) if abs(f - s) <= args.tolerance]
                kind = f"phase {near[0]}" if near else "other"
            rows.append({"demo_id": d.demo_id, "step": f, "kind": kind,
                         "log_bf": bf["total"], "log_bf_return": bf["return"],
                         "log_bf_motor": bf["motor"],
                         "model_before": plan.models[bf["q_before"]].name,
                         "model_after": plan.models[bf["q_after"]].name})
        print(f"{d.demo_id}: {len(spans) - 1} boundaries", file=sys.stderr, flush=True)
    df = pl.DataFrame(rows)
    with pl.Config(tbl_rows=200, tbl_width_chars=220, tbl_hide_dataframe_shape=True,
                   tbl_hide_column_data_types=True, float_precision=0):
        cls = pl.when(pl.col("kind").str.starts_with("phase")).then(pl.lit("phase")).otherwise(
            pl.col("kind"))
        qs = ((0.0, "min"), (0.1, "p10"), (0.5, "median"), (0.9, "p90"), (1.0, "max"))
        for by in (cls, pl.col("kind")):
            long = pl.concat([df.select(by.alias("kind"), pl.lit(part).alias("part"),
                                        pl.col(c).alias("v"))
                              for part, c in (("total", "log_bf"), ("motor", "log_bf_motor"),
                                              ("return", "log_bf_return"))])
            print(long.group_by("kind", "part", maintain_order=True).agg(
                pl.len().alias("n"), *[pl.col("v").quantile(q).alias(n) for q, n in qs])
                .sort("kind", "part"))
        rec = df.filter(pl.col("kind") == "recorded")["log_bf"]
        rest = df.filter(pl.col("kind") != "recorded")["log_bf"]
        if len(rec) and len(rest):
            thr = float(rec.min())
            print(f"a penalty just below the weakest recorded boundary's log BF ({thr:.0f}) "
                  f"would keep {int((rest >= thr).sum())} of {len(rest)} other boundaries")


if __name__ == "__main__":
    main()

"""Why does `select --segments auto` choose another space than select on the recorded segments?
The detected skill differs from the recorded segment in three ways; this relabels the recorded
tables one way at a time and selects again, so each way's effect on the choice is measured.

    python studies/auto_choice_parts/run.py RUN_DIR AUTO_RUN OUT_PREFIX
        [--segments turn,reposition,push] [--workers 2]

RUN_DIR: feature tables with the recorded labels and a selection made on them. AUTO_RUN: a run
with `segmentation/segments.parquet` for the same tables (and, for the last column, a selection
made with `--segments auto`). For a recorded segment S, K is the detected skill holding most of
its steps over all demonstrations (`labels.skill_of_recorded`, the vote evaluate and
benchmarks/segment.py use). The variants, each a copy of the tables under OUT_PREFIX-<variant>
with only the `segment` / `segment_index` labels changed, then `sas-pipe select --no-trends`:

- `local`: in each demonstration, S keeps only its steps that carry the detected skill holding
  most of S *in that demonstration*; its other steps become a segment of their own, `S~rest`
  (fitted, never compared). What is left is the cut inside S alone: the piece is S's own, in
  every demonstration, whatever name the merge gave it.
- `cut`: S keeps only its steps that carry K itself; the rest is `S~rest`. Against `local`: the
  demonstrations whose piece of S the merge named otherwise are gone (or a smaller piece
  stands in for them).
- `skill-S` (one run per S): every step that carries K, wherever it lies, is labelled S; S's
  other steps are `S~rest`; the other recorded segments keep their labels, less the steps K
  takes. Against `cut`: K's steps outside S, parts of other recorded segments mixed in. Its
  choice for S should be the auto selection's for K (the same rows; the control).

Every other segment keeps its recorded rows in `local` and `cut`, so those two runs also show
whether the cut alone moves the choices that agree. Printed: per S, the shares of its steps and
of K's that the two have in common, and the space each variant chooses.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import argparse
import subprocess

import numpy as np
import polars as pl

REST = "~rest"
REST_INDEX = 100  # a rest segment's index: after every recorded one, the same in every table


def detected_skill_per_step(df: pl.DataFrame, segments: pl.DataFrame) -> np.ndarray:
    """The detected skill of each row of one demonstration's table (rows in step order)."""
    from sas_pipe.artifacts.segments import apply
    return apply(df.select("demo_id", "step", "segment", "segment_index"),
                 segments)["segment"].to_numpy()


def relabel(df: pl.DataFrame, keep: dict[str, np.ndarray],
            take: tuple[str, np.ndarray] | None = None) -> pl.DataFrame:
    """The table (sorted by step) with each recorded segment S of `keep` cut to the rows where
    keep[S] is True (the others -> S~rest); with take = (S, mask), the rows of mask are S
    wherever they lie (their own recorded segment loses them)."""
    names = df["segment"].to_numpy().astype(object)
    index = df["segment_index"].to_numpy().copy()
    index_of = dict(zip(names, index))
    new_names, new_index = names.copy(), index.copy()
    for seg, mask in keep.items():
        rest = (names == seg) & ~mask
        new_names[rest] = seg + REST
        new_index[rest] = REST_INDEX + index_of.get(seg, 0)
    if take is not None:
        seg, mask = take
        new_names[mask] = seg
        new_index[mask] = index_of[seg]
    return df.with_columns(pl.Series("segment", new_names.astype(str), dtype=pl.String),
                           pl.Series("segment_index", new_index, dtype=df["segment_index"].dtype))


def local_mode(names: np.ndarray, skill: np.ndarray, seg: str) -> np.ndarray:
    """Rows of S that carry the skill holding most of S's rows in this demonstration."""
    inside = names == seg
    if not inside.any():
        return inside
    values, counts = np.unique(skill[inside], return_counts=True)
    return inside & (skill == values[np.argmax(counts)])


def main() -> None:
    from sas_pipe.artifacts.features import feature_tables
    from sas_pipe.artifacts.segments import load_segments, skill_of_recorded
    from sas_pipe.artifacts.selection import chosen

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("auto_run", type=Path)
    ap.add_argument("out_prefix")
    ap.add_argument("--segments", default="turn,reposition,push",
                    help="the recorded segments to take apart (comma list)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    wanted = [s for s in args.segments.split(",") if s]

    tables = feature_tables(args.run_dir)
    segments = load_segments(args.auto_run)
    skill_of = skill_of_recorded(tables, segments)
    missing = [s for s in wanted if s not in skill_of]
    if missing:
        sys.exit(f"error: no recorded segment {missing[0]!r} in {args.run_dir}")

    variants = {"local": None, "cut": None, **{f"skill-{s}": s for s in wanted}}
    shared = {s: [0, 0, 0] for s in wanted}  # |S & K|, |S|, |K|
    outs = {v: Path(f"{args.out_prefix}-{v}") for v in variants}
    todo = {v for v, out in outs.items() if not (out / "selection").exists()}
    for v in todo:
        (outs[v] / "features").mkdir(parents=True, exist_ok=True)
    for path in tables:
        df = pl.read_parquet(path).sort("step")
        meta = dict(pl.read_parquet_metadata(path))
        skill = detected_skill_per_step(df, segments)
        names = df["segment"].to_numpy()
        for s in wanted:
            k = skill == skill_of[s]
            shared[s][0] += int(((names == s) & k).sum())
            shared[s][1] += int((names == s).sum())
            shared[s][2] += int(k.sum())
        for v in todo:
            if v == "local":
                out = relabel(df, {s: local_mode(names, skill, s) for s in wanted})
            elif v == "cut":
                out = relabel(df, {s: skill == skill_of[s] for s in wanted})
            else:
                s = variants[v]
                k = skill == skill_of[s]
                out = relabel(df, {s: k}, take=(s, k))
            out.write_parquet(outs[v] / "features" / path.name, compression="zstd", metadata=meta)
    for v in sorted(todo):
        print(f"select {outs[v]} ...", flush=True)
        subprocess.run([str(Path(sys.executable).parent / "sas-pipe"), "select", str(outs[v]),
                        "--no-trends", "--workers", str(args.workers), "--quiet"], check=True)

    recorded = chosen(args.run_dir)
    auto = chosen(args.auto_run) if (args.auto_run / "selection").exists() else {}
    picks = {v: chosen(out) for v, out in outs.items()}
    print("\n| recorded segment S | its skill K | K's steps in S, of S's | of K's | on the recorded "
          "labels | local: S's own piece | cut: S & K | skill-S: all of K | auto selection (K) |")
    print("| --- | --- | ---: | ---: | --- | --- | --- | --- | --- |")
    for s in wanted:
        both, n_s, n_k = shared[s]
        k = skill_of[s]
        shown = [v or "none eligible" for v in (recorded.get(s), picks["local"].get(s),
                                                picks["cut"].get(s), picks[f"skill-{s}"].get(s),
                                                auto.get(k, "-"))]
        print(f"| {s} | {k} | {both / n_s:.1%} | {both / max(n_k, 1):.1%} | "
              + " | ".join(shown) + " |")
    others = [s for s in recorded if s not in wanted]
    if others:
        print("\nthe other segments (their rows unchanged in local and cut): "
              + "; ".join(f"{s} {recorded[s]} -> local {picks['local'].get(s)}, cut "
                          f"{picks['cut'].get(s)}" for s in others))


if __name__ == "__main__":
    main()

"""How stable is select's choice under boundary errors as small as segment's tolerance? The run's
recorded segment labels with every inner boundary moved by a few control steps, selected again.

    python studies/boundary_jitter/run.py RUN_DIR OUT_PREFIX [--draws 5] [--max-shift 5]
        [--seed 0] [--workers 2] [--move K:SHIFT]

RUN_DIR: a run with feature tables and a selection on its recorded segments. For each draw, every
inner boundary of every demonstration (the first step of segments 2-6) moves by an integer drawn
uniformly from [-max_shift, +max_shift] (`numpy.random.default_rng(seed + draw)`), the rows in
between taking the other segment's labels; the tables go to OUT_PREFIX-<draw>/features and
`sas-pipe select` runs on them with its defaults (`--no-trends`). Printed: per segment, the
space chosen on the recorded labels and in how many draws each space was chosen.

docs/segment.md's target for `select --segments auto` is the same space as on the recorded
segments in >= 5 of 6 skills, with boundaries found within +-5 steps. Where moving the recorded
boundaries by that much already changes the choice, the target asks for more than the choice
itself resolves there.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import argparse
import collections
import subprocess

import numpy as np
import polars as pl


def jittered(df: pl.DataFrame, rng: np.random.Generator | None, max_shift: int,
             move: tuple[int, int] | None = None) -> pl.DataFrame:
    """The table with its inner segment boundaries moved (labels only; rows and features kept):
    each by a draw from [-max_shift, max_shift], or, with move = (k, shift), only the first step
    of segment k (1-5) by `shift`. A boundary never moves past its neighbours: every segment
    keeps at least one row."""
    df = df.sort("step")
    index = df["segment_index"].to_numpy()
    names = df["segment"].to_list()
    starts = [0] + [i for i in range(1, len(index)) if index[i] != index[i - 1]]
    label_of = [(index[s], names[s]) for s in starts]
    moved = [0]
    for k, s in enumerate(starts[1:], start=1):
        nxt = starts[k + 1] if k + 1 < len(starts) else len(index)
        if move is None:
            shift = int(rng.integers(-max_shift, max_shift + 1))
        else:
            shift = move[1] if k == move[0] else 0
        moved.append(int(np.clip(s + shift, moved[-1] + 1, nxt - 1)))
    seg_of_row = np.searchsorted(np.array(moved), np.arange(len(index)), side="right") - 1
    return df.with_columns(
        pl.Series("segment_index", [label_of[k][0] for k in seg_of_row], dtype=df["segment_index"].dtype),
        pl.Series("segment", [label_of[k][1] for k in seg_of_row], dtype=pl.String))


def main() -> None:
    from sas_pipe.artifacts.features import feature_tables
    from sas_pipe.artifacts.selection import chosen

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("out_prefix")
    ap.add_argument("--draws", type=int, default=5)
    ap.add_argument("--max-shift", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--move", default=None, metavar="K:SHIFT",
                    help="instead of draws: move only boundary K (the first step of segment K, "
                         "1-5) by SHIFT steps in every demonstration (one run)")
    args = ap.parse_args()
    move = None
    if args.move is not None:
        k, shift = (int(v) for v in args.move.split(":"))
        move, args.draws = (k, shift), 1
    recorded = chosen(args.run_dir)
    tables = feature_tables(args.run_dir)
    picks: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for draw in range(args.draws):
        out = Path(f"{args.out_prefix}-{draw}")
        if not (out / "selection").exists():
            rng = np.random.default_rng(args.seed + draw) if move is None else None
            (out / "features").mkdir(parents=True, exist_ok=True)
            for path in tables:
                meta = dict(pl.read_parquet_metadata(path))
                jittered(pl.read_parquet(path), rng, args.max_shift, move).write_parquet(
                    out / "features" / path.name, compression="zstd", metadata=meta)
            subprocess.run([str(Path(sys.executable).parent / "sas-pipe"), "select", str(out),
                            "--no-trends", "--workers", str(args.workers), "--quiet"],
                           check=True)
        for seg, space in chosen(out).items():
            picks[seg][space] += 1
        print(f"draw {draw}: " + ", ".join(f"{s} {a}" for s, a in chosen(out).items()),
              flush=True)
    print(f"\n| segment | on the recorded labels | chosen over {args.draws} draws (boundaries "
          f"+-{args.max_shift} steps) | same as recorded |")
    print("| --- | --- | --- | ---: |")
    for seg, space in recorded.items():
        counts = ", ".join(f"{a} {n}" for a, n in picks[seg].most_common())
        print(f"| {seg} | {space} | {counts} | {picks[seg][space]} of {args.draws} |")


if __name__ == "__main__":
    main()

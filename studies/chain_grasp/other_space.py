"""Does a grasp space that reads the handle's blob survive the learned approach better than the
chosen one (which does not see the hub)? The chain again, with another grasp space.

    python studies/chain_grasp/other_space.py RUN OUT SPACE --demos demo-003000,... [--workers 2]

Copies RUN to OUT (RUN is not touched; OUT must not exist), makes SPACE the grasp's `selected`
space in OUT's selection (a diagnostic: no rule chose it), runs `sas-pipe evaluate OUT --chain
--demos ...` and prints on which starts the grasp reached its goal after the learned approach.
The approach's policy and starts are RUN's, so its ends are the same as in RUN's own chain.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import polars as pl

OUTPUTS = ("chain.parquet", "chain_paths.parquet")   # evaluate's chain outputs: not copied


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("space", help="the grasp space to chain with (an eligible one)")
    ap.add_argument("--demos", required=True, help="comma-separated start logs' demo ids")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    if args.out.exists():
        sys.exit(f"error: {args.out} exists; give a new directory")
    shutil.copytree(args.run, args.out, ignore=shutil.ignore_patterns(*OUTPUTS))

    path = args.out / "selection" / "selection.parquet"
    sel = pl.read_parquet(path)
    grasp = sel.filter((pl.col("segment") == "grasp") & pl.col("eligible"))
    if args.space not in grasp["abstraction"].to_list():
        sys.exit(f"error: {args.space} is not an eligible grasp space of {args.run}")
    sel.with_columns(selected=pl.when(pl.col("segment") == "grasp")
                     .then(pl.col("abstraction") == args.space)
                     .otherwise(pl.col("selected"))).write_parquet(path)
    meta_path = args.out / "selection" / "selection.json"
    meta = json.loads(meta_path.read_text())
    meta["chosen"]["grasp"] = args.space
    meta_path.write_text(json.dumps(meta, indent=1))

    subprocess.run([sys.executable, "-m", "sas_pipe.cli", "evaluate", str(args.out), "--chain",
                    "--demos", args.demos, "--workers", str(args.workers)], check=True)
    chain = pl.read_parquet(args.out / "evaluate" / "chain.parquet")
    reached = chain.filter((pl.col("skill") == "approach") & pl.col("reached"))["demo_id"]
    grasped = chain.filter((pl.col("skill") == "grasp") & pl.col("reached"))["demo_id"]
    print(f"grasp {args.space}: reached after the learned approach on {len(grasped)} of the "
          f"{len(reached)} starts whose approach reached its goal: {', '.join(grasped)}")


if __name__ == "__main__":
    main()

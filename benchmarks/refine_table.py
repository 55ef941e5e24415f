"""Print docs/refine.md's tables from a refined run: episodes to 90% success per segment and
space, whether the chosen space is the fastest from its fitted policy, and the curves.

    python benchmarks/refine_table.py RUN_DIR

RUN_DIR must hold RUN/refine/curves.parquet (`sas-pipe refine RUN_DIR ...`). Reads only files;
runs nothing. "Fastest" compares episodes to 90% from the fitted policy among the spaces that
reached it; a space that never reached 90% within the budget is slower than any that did.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])


def main() -> None:
    import polars as pl

    from sas_pipe.artifacts.curves import REFINE_DIR, load_curves

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    args = ap.parse_args()
    curves = load_curves(args.run_dir)
    # refine writes its summary beside curves.parquet: per curve, the episodes to 90% success
    # (summary.parquet) and the same as a markdown table (summary.md)
    out = args.run_dir / REFINE_DIR
    summary = pl.read_parquet(out / "summary.parquet")
    print((out / "summary.md").read_text())
    print("| segment | fastest from its fitted policy | chosen reaches 90% (fitted) | "
          "chosen is fastest |")
    print("| --- | --- | --- | --- |")
    for seg in dict.fromkeys(summary["segment"].to_list()):
        s = summary.filter((pl.col("segment") == seg) & (pl.col("start") == "fitted"))
        reached = s.filter(pl.col("episodes_to_threshold").is_not_null())
        best = (reached.filter(pl.col("episodes_to_threshold")
                               == reached["episodes_to_threshold"].min())
                if reached.height else reached)
        names = ", ".join(f"{r['space']} ({r['abstraction']})" for r in best.iter_rows(
            named=True)) or "none reached 90%"
        ch = s.filter(pl.col("space") == "chosen")
        ch_e = ch["episodes_to_threshold"][0] if ch.height else None
        fastest = ("n/a" if not ch.height else "yes" if ch_e is not None and best.height
                   and ch_e == best["episodes_to_threshold"][0] else "no")
        tie = " (tie)" if fastest == "yes" and best.height > 1 else ""
        print(f"| {seg} | {names} | {'-' if ch_e is None else ch_e} | {fastest}{tie} |")
    print()
    print("Success rate after each batch (episode: explored episodes so far):")
    print()
    pivot = (curves.with_columns(pl.format("{}/{}", "space", "start").alias("curve"))
             .sort("segment", "space", "start", "episode"))
    for seg in dict.fromkeys(curves["segment"].to_list()):
        c = pivot.filter(pl.col("segment") == seg)
        for key in dict.fromkeys(c["curve"].to_list()):
            k = c.filter(pl.col("curve") == key)
            pts = ", ".join(f"{e}: {r:.2f}" for e, r in zip(k["episode"], k["success_rate"]))
            print(f"- {seg} {key} ({k['abstraction'][0]}): {pts}")
    manifest = args.run_dir / "manifest.json"
    if manifest.is_file():
        entry = json.loads(manifest.read_text()).get("stages", {}).get("refine", {})
        print()
        print("refine config:", json.dumps(entry.get("config", {}), sort_keys=True))
        print("starts:", ", ".join(entry.get("starts", [])))


if __name__ == "__main__":
    main()

"""Rollouts per minute of `sas-pipe refine` with 1 and 2 workers, on the same curves.

    python benchmarks/refine.py RUN_DIR [--segments turn] [--spaces chosen] [--episodes 24]
                                [--heldout 3] [--workers 1 2] [--out DIR]
    python benchmarks/refine.py RUN_DIR --table     # the tables of a refined run, runs nothing

RUN_DIR needs a selection and at least --heldout held-out logs in RUN_DIR/evaluate/logs (one
`sas-pipe evaluate` has run). For each worker count a fresh copy of the run (its logs, features
and selection linked, its held-out logs copied, so RUN_DIR is never written) under --out gets
the same `sas-pipe refine --segments S --spaces P --from fitted --episodes E --heldout H`, in a
fresh subprocess: worker start-up is included, as refine pays it once per invocation. Prints
wall time, the CPU seconds of the subprocess and its workers, the rollouts run (explored
episodes and the evaluations after each batch, from curves.parquet), rollouts per minute and
the speed-up of the last worker count over the first; and checks that every count wrote the
same curves.

The machine this project is measured on is shared: CPU seconds are the load-independent
figure, and wall-time speed-ups are only worth quoting from an idle machine (`uptime`).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# benchmarks/select.py would shadow the standard library's `select` (subprocess imports it)
sys.path[0] = str(Path(__file__).resolve().parents[1])

import argparse
import json
import resource
import shutil
import subprocess
import tempfile
import time

# One thread per library, set before numpy, polars or the simulator load: a figure is one
# core's, and two runs side by side do not compete inside each other's thread pools.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "POLARS_MAX_THREADS",
             "RAYON_NUM_THREADS"):
    os.environ[_var] = "1"

import polars as pl

from sas_pipe.artifacts.curves import load_curves

LINKED = ("logs", "features", "selection", "manifest.json")


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def fresh_copy(run: Path, dest: Path) -> Path:
    """A run directory that refine can write into without touching `run`."""
    shutil.rmtree(dest, ignore_errors=True)
    dest.mkdir(parents=True)
    for name in LINKED:
        if (run / name).exists():
            (dest / name).symlink_to((run / name).resolve())
    shutil.copytree(run / "evaluate" / "logs", dest / "evaluate" / "logs")
    return dest


def refine_once(run: Path, args: argparse.Namespace, workers: int) -> tuple[float, float]:
    cmd = [sys.executable, "-m", "sas_pipe.cli", "refine", str(run), "--segments",
           args.segments, "--spaces", args.spaces, "--from", "fitted", "--episodes",
           str(args.episodes), "--heldout", str(args.heldout), "--workers", str(workers)]
    t0, c0 = time.perf_counter(), _children_cpu()
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
    if res.returncode != 0:
        raise SystemExit(f"error: {' '.join(cmd)}: {res.stderr.strip()[-500:]}")
    return wall, cpu


def rollouts(curves: pl.DataFrame) -> int:
    """Explored episodes (each curve's last `episode`) and evaluations (`n_eval` per batch)."""
    explored = curves.group_by("segment", "space", "start").agg(pl.col("episode").max())
    return int(explored["episode"].sum() + curves["n_eval"].sum())


def print_tables(run_dir: Path) -> None:
    """docs/refine.md's tables from a refined run (--table): episodes to 90% success per
    segment and space, whether the chosen space is the fastest from its fitted policy, the
    curves. Reads only files; runs nothing."""
    from sas_pipe.artifacts.curves import REFINE_DIR

    curves = load_curves(run_dir)
    # refine writes its summary beside curves.parquet: per curve, the episodes to 90% success
    # (summary.parquet) and the same as a markdown table (summary.md)
    out = run_dir / REFINE_DIR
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
    manifest = run_dir / "manifest.json"
    if manifest.is_file():
        entry = json.loads(manifest.read_text()).get("stages", {}).get("refine", {})
        print()
        print("refine config:", json.dumps(entry.get("config", {}), sort_keys=True))
        print("starts:", ", ".join(entry.get("starts", [])))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--segments", "--segment", default="turn")
    ap.add_argument("--spaces", default="chosen")
    ap.add_argument("--episodes", type=int, default=24)
    ap.add_argument("--heldout", type=int, default=3)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--table", action="store_true",
                    help="only print the tables of RUN_DIR's refine outputs (runs nothing)")
    ap.add_argument("--out", type=Path, default=None,
                    help="where the copies go (default: a temporary folder, removed)")
    args = ap.parse_args()
    if args.table:
        print_tables(args.run_dir)
        return
    have = sorted((args.run_dir / "evaluate" / "logs").glob("*.mcap"))
    if len(have) < args.heldout:
        raise SystemExit(f"error: {args.run_dir}/evaluate/logs has {len(have)} held-out log(s),"
                         f" --heldout is {args.heldout}: run `sas-pipe evaluate` first")
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        print(f"sas-pipe refine --segments {args.segments} --spaces {args.spaces} --from fitted "
              f"--episodes {args.episodes} --heldout {args.heldout}; load average before: "
              f"{os.getloadavg()[0]:.2f}")
        rates, curves = [], []
        for w in args.workers:
            run = fresh_copy(args.run_dir, out / f"workers-{w}")
            wall, cpu = refine_once(run, args, w)
            c = load_curves(run).sort("segment", "space", "start", "batch")
            n = rollouts(c)
            curves.append(c)
            rates.append(60 * n / wall)
            print(f"workers {w}: {wall:.1f} s wall, {cpu:.1f} s CPU, {n} rollouts, "
                  f"{rates[-1]:.1f} rollouts/min; load average after {os.getloadavg()[0]:.2f}")
        print("same curves with every worker count:", all(c.equals(curves[0]) for c in curves))
        if len(rates) > 1:
            print(f"speed-up {args.workers[-1]} vs {args.workers[0]} worker(s): "
                  f"{rates[-1] / rates[0]:.2f}x")


if __name__ == "__main__":
    main()

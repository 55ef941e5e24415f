"""Rollouts per minute of `sas-pipe refine` with 1 and 2 workers, on the same curves.

    python benchmarks/refine.py RUN_DIR [--segments turn] [--spaces chosen] [--episodes 24]
                                [--heldout 3] [--workers 1 2] [--out DIR]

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--segments", "--segment", default="turn")
    ap.add_argument("--spaces", default="chosen")
    ap.add_argument("--episodes", type=int, default=24)
    ap.add_argument("--heldout", type=int, default=3)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", type=Path, default=None,
                    help="where the copies go (default: a temporary folder, removed)")
    args = ap.parse_args()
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

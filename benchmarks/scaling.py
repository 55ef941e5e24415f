"""Wall time and peak memory of featurize + select for 10, 100 and 1000 demonstrations, at 1
and 2 workers. Prints a Markdown table; run from the repository root:

    python benchmarks/scaling.py                         # defaults below
    python benchmarks/scaling.py --sizes 10 100 --workers 1 2

The inputs are real: `--base-demos` demonstrations are recorded once (cached in --work) and
featurized. Larger batches repeat those logs under new names (featurize reads every file in
full whatever its content, so its cost is that of N distinct logs) and repeat their feature
tables with new demo ids for select (its cost depends on the samples, not on their values).
featurize is measured up to --featurize-max demonstrations (1000 logs cost about as long as
recording the figures is worth); select at every size.

Each measurement runs in a fresh subprocess: wall time is the stage call's, peak memory is the
largest resident set of the driver and of any one worker (ru_maxrss), so "flat memory" means
that neither grows with the number of demonstrations; CPU time of the driver and of all workers
(ru_utime + ru_stime) is the load-independent figure on a shared machine.
"""

from __future__ import annotations

import os
import sys

# benchmarks/select.py would shadow the standard library's `select` (subprocess imports it)
# when this folder is first on sys.path, as it is for a script run from here: drop the folder.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

import argparse
import json
import shutil
import subprocess
import textwrap
from pathlib import Path

import polars as pl

ROOT = Path(__file__).resolve().parent.parent

CHILD = textwrap.dedent("""
    import json, resource, sys, time
    from sas_pipe.engine import EngineConfig
    stage, run_dir, workers = sys.argv[1], sys.argv[2], int(sys.argv[3])
    engine = EngineConfig(workers=workers, progress=False)
    t0 = time.perf_counter()
    if stage == "featurize":
        from sas_pipe.featurize import featurize
        featurize(run_dir, None, engine)
    else:
        from sas_pipe.select import select
        select(run_dir, None, engine)
    wall = time.perf_counter() - t0
    kib = lambda who: resource.getrusage(who).ru_maxrss
    cpu = lambda who: resource.getrusage(who).ru_utime + resource.getrusage(who).ru_stime
    print(json.dumps({"wall_s": wall, "driver_mib": kib(resource.RUSAGE_SELF) / 1024,
                      "worker_mib": kib(resource.RUSAGE_CHILDREN) / 1024,
                      "driver_cpu_s": cpu(resource.RUSAGE_SELF),
                      "worker_cpu_s": cpu(resource.RUSAGE_CHILDREN)}))
""")


def measure(stage: str, run_dir: Path, workers: int) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", CHILD, stage, str(run_dir), str(workers)],
                         check=True, capture_output=True, text=True, env=env, cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])


def base_run(work: Path, demos: int) -> Path:
    """Record and featurize `demos` real demonstrations once (reused on later runs)."""
    from sas_pipe.engine import EngineConfig
    from sas_pipe.featurize import featurize
    from sas_pipe.record import record

    base = work / "base"
    engine = EngineConfig(workers=2, progress=sys.stderr.isatty())
    summary = record(base, None, engine, demos=demos, seed=0)
    print(summary.line(), file=sys.stderr)
    featurize(base, None, engine)
    return base


def replicate_logs(base: Path, run: Path, n: int) -> None:
    logs = sorted((base / "logs").glob("*.mcap"))
    (run / "logs").mkdir(parents=True, exist_ok=True)
    for i in range(n):
        dst = run / "logs" / f"demo-{900000 + i:06d}.mcap"
        if not dst.exists():
            os.link(logs[i % len(logs)], dst)


def replicate_tables(base: Path, run: Path, n: int) -> None:
    """Feature tables for n demonstrations: the base tables with new demo ids, same metadata."""
    tables = sorted((base / "features").glob("*.parquet"))
    out = run / "features"
    out.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        dst = out / f"demo-{900000 + i:06d}.parquet"
        if dst.exists():
            continue
        src = tables[i % len(tables)]
        meta = {k: v for k, v in pl.read_parquet_metadata(src).items() if k != "ARROW:schema"}
        df = pl.read_parquet(src).with_columns(pl.lit(dst.stem).alias("demo_id"))
        df.write_parquet(dst, metadata=meta)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--base-demos", type=int, default=10)
    ap.add_argument("--featurize-max", type=int, default=100)
    ap.add_argument("--work", type=Path, default=Path("/tmp/sas-pipe-scaling"))
    args = ap.parse_args()

    base = base_run(args.work, args.base_demos)
    rows = []
    for n in args.sizes:
        for workers in args.workers:
            row = {"demos": n, "workers": workers}
            if n <= args.featurize_max:
                run = args.work / f"featurize-n{n}-w{workers}"
                shutil.rmtree(run, ignore_errors=True)
                replicate_logs(base, run, n)
                row["featurize"] = measure("featurize", run, workers)
                shutil.rmtree(run, ignore_errors=True)
            run = args.work / f"select-n{n}-w{workers}"
            shutil.rmtree(run, ignore_errors=True)
            replicate_tables(base, run, n)
            row["select"] = measure("select", run, workers)
            shutil.rmtree(run, ignore_errors=True)
            rows.append(row)
            print(json.dumps(row), file=sys.stderr)

    def cell(m: dict | None) -> str:
        if m is None:
            return "-"
        return f"{m['wall_s']:.1f} s, {m['driver_mib']:.0f} / {m['worker_mib']:.0f} MiB"

    def cpu(m: dict | None) -> str:
        # CPU seconds of the driver and of all its workers: unlike wall time, not inflated by
        # other jobs on a shared machine; the driver's is the serial part a second worker
        # cannot shorten (Amdahl: speed-up <= total / (driver + workers / n)).
        if m is None or "driver_cpu_s" not in m:
            return "-"
        return f"{m['driver_cpu_s']:.1f} / {m['worker_cpu_s']:.1f} s"

    print("| demos | workers | featurize: wall, peak driver / worker RSS "
          "| select: wall, peak driver / worker RSS | select: CPU driver / workers |")
    print("| ---: | ---: | --- | --- | --- |")
    for r in rows:
        print(f"| {r['demos']} | {r['workers']} | {cell(r.get('featurize'))} "
              f"| {cell(r['select'])} | {cpu(r['select'])} |")


if __name__ == "__main__":
    main()

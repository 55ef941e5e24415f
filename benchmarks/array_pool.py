"""What select's trend array pool saves: filling a fresh Inc_A-sized array against a reused one.

A trend task's Inc_A is a (T_max, p, p) float64 array; fresh memory pays a page fault per
4 kB on first touch, a reused one (sas_pipe.select.trends.ArrayPool) a memset.

    python benchmarks/array_pool.py [--steps 200] [--basis 201] [--repeats 5]
    python benchmarks/array_pool.py --select RUN   # select with trends, pooled and not

With --select, runs `select` (one worker, trends on) on RUN's feature tables twice, with the
pool and with a pool that never gives an array back, and prints each run's wall and CPU time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

# benchmarks/select.py would shadow the standard library's `select` (see benchmarks/record.py)
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import numpy as np

from sas_pipe.select.trends import ArrayPool


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200, help="T_max")
    ap.add_argument("--basis", type=int, default=201, help="p, basis functions")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--select", type=Path, default=None, help="a run with feature tables")
    args = ap.parse_args()
    if args.select is not None:
        compare_select(args.select)
        return
    shape = (args.steps, args.basis, args.basis)

    def fill(arr: np.ndarray) -> None:
        arr += 1.0     # touches every page, as the rank-k updates do

    fresh, reused = [], []
    pool = ArrayPool()
    pool.give_back(np.zeros(shape))
    for _ in range(args.repeats):
        t = time.perf_counter()
        a = ArrayPool().zeros(shape)        # an empty pool: fresh memory
        fill(a)
        fresh.append(time.perf_counter() - t)
        del a
        t = time.perf_counter()
        b = pool.zeros(shape)               # a pooled array, zeroed again
        fill(b)
        reused.append(time.perf_counter() - t)
        pool.give_back(b)
    mib = np.prod(shape) * 8 / 2 ** 20
    print(f"Inc_A {shape} ({mib:.0f} MiB): fresh {1e3 * min(fresh):.0f} ms, "
          f"reused {1e3 * min(reused):.0f} ms (best of {args.repeats})")


def compare_select(run: Path) -> None:
    from sas_pipe.engine import EngineConfig
    from sas_pipe.select import trends
    from sas_pipe.select.config import SelectConfig
    from sas_pipe.select.stage import select

    class NoReuse(ArrayPool):
        def give_back(self, arr: np.ndarray) -> None:   # every Inc_A fresh memory
            pass

    pooled = trends.PROCESS_POOL
    for name, pool in (("pooled", pooled), ("fresh", NoReuse()), ("pooled again", pooled)):
        trends.PROCESS_POOL = pool
        t, c = time.perf_counter(), time.process_time()
        select(run, SelectConfig(), EngineConfig(workers=1, progress=False))
        print(f"select {run} ({name}): {time.perf_counter() - t:.1f} s wall, "
              f"{time.process_time() - c:.1f} s CPU", flush=True)
    trends.PROCESS_POOL = pooled


if __name__ == "__main__":
    main()

"""Does reusing select's trend arrays pay? Filling a fresh Inc_A-sized array against a reused one.

A trend task's Inc_A is a (T_max, p, p) float64 array. select's trends used to keep freed ones
in a module-global pool for the next task, against the page faults of fresh memory; this
measures what that saved per array: a fresh np.zeros filled, against a kept array zeroed
again (a memset) and filled. (The whole-select comparison, pooled / never given back / pooled,
was this script's `--select RUN` at commit db67786, where the pool still existed.)

    python studies/array_pool/run.py [--steps 200] [--basis 201] [--repeats 7]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200, help="T_max")
    ap.add_argument("--basis", type=int, default=201, help="p, basis functions")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    shape = (args.steps, args.basis, args.basis)
    fresh, reused = [], []
    kept = np.zeros(shape)
    kept += 1.0
    for _ in range(args.repeats):
        t = time.perf_counter()
        a = np.zeros(shape)
        a += 1.0          # touches every page, as the rank-k updates do
        fresh.append(time.perf_counter() - t)
        del a
        t = time.perf_counter()
        kept.fill(0.0)
        kept += 1.0
        reused.append(time.perf_counter() - t)
    mib = np.prod(shape) * 8 / 2 ** 20
    print(f"Inc_A {shape} ({mib:.0f} MiB), best of {args.repeats}: fresh "
          f"{1e3 * min(fresh):.0f} ms, reused {1e3 * min(reused):.0f} ms; "
          f"the first fresh one {1e3 * fresh[0]:.0f} ms")


if __name__ == "__main__":
    main()

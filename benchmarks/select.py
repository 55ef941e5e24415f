"""Speed (and memory) of select's fit. Prints its figures; run from the repository root:

    python benchmarks/select.py                 # fit and trend speed
    python benchmarks/select.py --memory        # + peak memory, 10 vs 1000 demonstrations

Speed: samples x abstractions per second of the Fig. 2 statistics for one 201-function RBF
basis (4 variables x 50, and 8 variables x 25), measured in one run for
  (a) the literal one-sample-at-a-time loop (sequential_stats),
  (b) the same accumulations as dense matrix products (batch_stats, method="dense": the BLAS
      bound),
  (c) the blocked banded accumulation (batch_stats, method="banded", the default),
and the per-step trends (trends.TrendAccumulator over the same demonstrations) against the fit
without them (batch_stats + one solve). Trajectories are smooth random walks (a robot's
features move a little each control step). BLAS is pinned to one thread (--threads) because
this machine's two cores are shared: the figures are then stable and per core.
Every timing is the best of several repeats, interleaved so load changes hit all methods alike.
"""

from __future__ import annotations

import os
import sys

# This file is named select.py, like the standard library's `select` module; run as a script
# its folder comes first on sys.path and would shadow it (polars imports it). Drop the folder.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

import argparse


def _args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, default=20, help="demonstrations per measurement")
    ap.add_argument("--trend-demos", type=int, nargs="+", default=(20, 100),
                    help="demonstration counts at which the trends / fit ratio is measured")
    ap.add_argument("--steps", type=int, default=200, help="samples per demonstration")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", default="1", help="BLAS threads (OPENBLAS_NUM_THREADS)")
    ap.add_argument("--memory", action="store_true",
                    help="also run select on 10 and 1000 synthetic demonstrations (20 "
                         "abstractions, 6 segments) in subprocesses and compare peak memory")
    ap.add_argument("--memory-demos", type=int, nargs=2, default=(10, 1000))
    return ap.parse_args()


ARGS = _args() if __name__ == "__main__" else None
if ARGS is not None:
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = ARGS.threads

import resource
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from sas_pipe.fitting.trends import TrendAccumulator
from sas_pipe.model.basis import Basis
from sas_pipe.model.stats import Stats, batch_stats, segment_rewards, sequential_stats, solve

RHO = 0.95


def trajectories(rng, n_demos: int, T: int, n_vars: int) -> list[np.ndarray]:
    """Smooth random walks in [0, 1]: drift plus a small step (about 0.4 RBF spacings)."""
    out = []
    for _ in range(n_demos):
        drift = rng.uniform(-0.002, 0.002, n_vars)
        x = rng.uniform(0.2, 0.8, n_vars) + np.cumsum(drift + rng.normal(0, 0.006, (T, n_vars)),
                                                       axis=0)
        out.append(np.clip(x, 0.0, 1.0))
    return out


def best_time(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def speed(n_vars: int, args: argparse.Namespace) -> None:
    rng = np.random.default_rng(7)
    cols = [f"s.bench.v{i}" for i in range(n_vars)]
    basis = Basis.rbf(cols, {c: (0.0, 1.0) for c in cols})
    p = basis.n_basis
    demos = trajectories(rng, args.demos, args.steps, n_vars)
    bands = [basis.band(X) for X in demos]
    acts = [rng.normal(size=(args.steps, 2)) for _ in demos]
    r = segment_rewards(args.steps)
    n_samples = args.demos * args.steps

    def fit(method: str) -> Stats:
        total = Stats.zeros(p, 2)
        for (c, v), a in zip(bands, acts):
            total.add(batch_stats(c, v, p, a, r, RHO, method))
        return total

    def trend_ratio(n: int) -> tuple[float, float]:
        """(fit + solve, fit with per-step trends) in us per sample, on n demonstrations."""
        more = trajectories(np.random.default_rng(n), n, args.steps, n_vars)
        nb = [basis.band(X) for X in more]
        na = [rng.normal(size=(args.steps, 2)) for _ in more]

        def fit_solve() -> None:
            total = Stats.zeros(p, 2)
            for (c, v), a in zip(nb, na):
                total.add(batch_stats(c, v, p, a, r, RHO, "banded"))
            solve(total, 1e-8, with_rank=False)

        def with_trends() -> None:
            fit_solve()
            acc = TrendAccumulator(args.steps, p, segment_rewards(args.steps))
            for c, v in nb:
                acc.add_demo(c, v, r, RHO)
            acc.errors(RHO, 1e-8)

        reps = max(1, args.repeats // 2)
        t_fit = min(best_time(fit_solve, 1) for _ in range(reps))
        t_tr = min(best_time(with_trends, 1) for _ in range(reps))
        return 1e6 * t_fit / (n * args.steps), 1e6 * t_tr / (n * args.steps)

    Phi0 = basis.dense(demos[0])
    n_lit = min(args.steps, 100)
    timings = {"literal": [], "dense": [], "banded": []}
    for _ in range(args.repeats):
        timings["literal"].append(best_time(lambda: sequential_stats(Phi0[:n_lit], acts[0][:n_lit],
                                                                     r[:n_lit], RHO), 1) / n_lit)
        timings["dense"].append(best_time(lambda: fit("dense"), 1) / n_samples)
        timings["banded"].append(best_time(lambda: fit("banded"), 1) / n_samples)
    us = {k: 1e6 * min(v) for k, v in timings.items()}
    sd, sb = solve(fit("dense"), 1e-8), solve(fit("banded"), 1e-8)
    agree_v = abs(sd.e_value - sb.e_value) / abs(sd.e_value)
    agree_p = abs(sd.e_policy - sb.e_policy) / abs(sd.e_policy)
    band_width = basis.band_width
    print(f"\n{n_vars} variables x {basis.n_per_var[0]} RBFs + 1 = {p} functions; "
          f"{args.demos} demonstrations x {args.steps} samples; at most {band_width} live "
          f"functions per variable per sample")
    for k, label in (("literal", "(a) literal per-sample loop"),
                     ("dense", "(b) dense matrix products"),
                     ("banded", "(c) blocked banded (default)")):
        print(f"  {label:32s} {us[k]:8.2f} us/sample  {1e6 / us[k]:12,.0f} samples x "
              f"abstractions / s")
    print(f"  banded / dense time: {us['banded'] / us['dense']:.2f}  "
          f"(literal / dense: {us['literal'] / us['dense']:.1f})")
    print(f"  e_value banded vs dense: {agree_v:.1e} relative; e_policy: {agree_p:.1e}")
    for n in args.trend_demos:
        f, t = trend_ratio(n)
        print(f"  {n:4d} demonstrations: fit + solve {f:.2f} us/sample; fit + solve + per-step "
              f"trends {t:.2f} us/sample: ratio {t / f:.2f}")


def memory(args: argparse.Namespace) -> None:
    """Peak RSS of `sas-pipe select` on small and large synthetic runs (20 abstractions)."""
    from sas_pipe.constants import SEGMENTS
    from sas_pipe.testing.synthetic import SyntheticSpec, write_run

    groups = tuple((f"g{i:02d}", 2 + i % 7) for i in range(20))
    spec = SyntheticSpec(groups=groups, signal="g03", segments=SEGMENTS, min_len=8,
                         max_len=16)
    print("\nmemory: 20 abstractions (+1 on an inactive motor), 6 segments of 8-16 samples, "
          "rbf basis")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.memory_demos:
            run = Path(tmp) / f"run{n}"
            lib = write_run(run, spec, n, seed=11)
            code = ("import resource, sys, time; from sas_pipe.cli import main; t=time.time()\n"
                    "rc = 0\ntry:\n    main(sys.argv[1:])\nexcept SystemExit as e:\n    rc = e.code\n"
                    "print('PEAK_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,"
                    " 'SECONDS', round(time.time()-t, 1), 'RC', rc)")
            cmd = [sys.executable, "-c", code, "select", str(run), "--abstractions", str(lib),
                   "--workers", "1"]
            out = subprocess.run(cmd, capture_output=True, text=True, env=os.environ, check=False)
            line = [ln for ln in out.stdout.splitlines() if ln.startswith("PEAK_KB")]
            print(f"  {n:5d} demonstrations: {line[0] if line else out.stderr[-300:]}")


def main() -> None:
    args = ARGS
    print(f"benchmarks/select.py  (BLAS threads: {args.threads}; "
          f"command: python benchmarks/select.py {' '.join(sys.argv[1:])})")
    for n_vars in (4, 8):
        speed(n_vars, args)
    if args.memory:
        memory(args)
    print(f"\nbenchmark peak RSS: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()

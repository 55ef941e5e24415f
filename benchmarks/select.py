"""Speed of select's fit, and of select itself. Prints its figures with the bounds of issue 31;
run from the repository root:

    python benchmarks/select.py                       # the accumulation and the trends
    python benchmarks/select.py --run RUN --workers 2 # + `sas-pipe select RUN` wall time
    python benchmarks/select.py --run RUN --run-only  # that wall time alone, with the bound

Accumulation: microseconds per sample of the Fig. 2 statistics of one ~200-function RBF basis,
at 4 variables x 50 and 8 x 25 (the issue's shapes) and at every shape of the default library
(6 x 33, 9 x 22, 10 x 20, 13 x 15), measured in one run for
  (a) the literal one-sample-at-a-time loop (sequential_stats),
  (b) dense matrix products over all functions (batch_stats method "dense"),
  (c) the blocked banded accumulation (method "banded"),
  (d) one product over the functions the samples activate (method "live", the default),
  (e) the same, as select's map makes and sums them: packed to those functions
      (batch_stats_live, model.packed.add_packed), never the full arrays,
with the bounds: live no slower than dense at every shape, at least 5x faster at 4 x 50, for
(d) and for (e), which is what select runs.
Then the per-step trends (fitting.trends.TrendAccumulator over the live functions) against
the fit without them (batch_stats + one solve). Trajectories are smooth random walks (a
robot's features move a little each control step). BLAS is pinned to one thread (--threads)
because this machine's two cores are shared: the figures are then per core. Timings are
medians of interleaved repeats, so load changes hit all methods alike; quote them as ratios.
--run: the median wall time of `sas-pipe select --workers W --force` on a copy of RUN (imports
included, as a user waits; RUN itself is not touched), against the bound of 6 s at 20
demonstrations on 2 idle cores, with its CPU time and the load. The CPU time is every process
the command started (the workers, and a fork server whose workers are not the command's
children: this process is their subreaper and waits for them all). --against DIR: the same
command run from DIR's code (`python -m sas_pipe.cli` with DIR first on PYTHONPATH) alternately
with this checkout's, on its own copy, and the ratio of the medians (a loaded machine slows
both alike). Memory flat in the number of demonstrations: tests/select/test_memory.py.
"""

from __future__ import annotations

import os
import sys

# This file is named select.py, like the standard library's `select` module; run as a script
# its folder comes first on sys.path and would shadow it (polars imports it). Drop the folder.
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != HERE]

import argparse
from pathlib import Path


def parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, default=20, help="demonstrations per measurement")
    ap.add_argument("--trend-demos", type=int, nargs="+", default=(20, 100),
                    help="demonstration counts at which the trends / fit ratio is measured")
    ap.add_argument("--steps", type=int, default=200, help="samples per demonstration")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--threads", default="1", help="BLAS threads (OPENBLAS_NUM_THREADS)")
    ap.add_argument("--run", type=Path, default=None,
                    help="a run with feature tables: also time `sas-pipe select RUN`")
    ap.add_argument("--workers", type=int, default=2, help="select's workers with --run")
    ap.add_argument("--run-repeats", type=int, default=3)
    ap.add_argument("--run-only", action="store_true",
                    help="with --run: only the select wall time (no accumulation benchmarks)")
    ap.add_argument("--against", type=Path, default=None,
                    help="with --run: a checkout of other code (e.g. `git worktree add DIR "
                         "COMMIT`), run alternately with this one: the ratio of their times")
    return ap.parse_args()


ARGS = parse_args() if __name__ == "__main__" else None
USER_ENV = dict(os.environ)   # `sas-pipe select` runs as a user runs it: BLAS threads unpinned
if ARGS is not None:
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = ARGS.threads

import resource
import shutil
import subprocess
import time

import numpy as np

from sas_pipe.fitting.trends import TrendAccumulator
from sas_pipe.model.basis import Basis
from sas_pipe.model.packed import Packed, add_packed
from sas_pipe.model.stats import (
    Stats,
    batch_stats,
    batch_stats_live,
    live_columns,
    segment_rewards,
    sequential_stats,
    solve,
)

RHO = 0.95
# (variables, RBFs per variable) of the default library's abstractions (200 // n_vars each)
LIBRARY_SHAPES = ((6, 33), (9, 22), (10, 20), (13, 15))


def trajectories(rng, n_demos: int, T: int, n_vars: int) -> list[np.ndarray]:
    """Smooth random walks in [0, 1]: drift plus a small step (about 0.4 RBF spacings)."""
    out = []
    for _ in range(n_demos):
        drift = rng.uniform(-0.002, 0.002, n_vars)
        x = rng.uniform(0.2, 0.8, n_vars) + np.cumsum(drift + rng.normal(0, 0.006, (T, n_vars)),
                                                       axis=0)
        out.append(np.clip(x, 0.0, 1.0))
    return out


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


METHODS = ("dense", "banded", "live", "packed")


def speed(n_vars: int, n_rbf: int, args: argparse.Namespace, trends: bool) -> dict:
    rng = np.random.default_rng(7)
    cols = [f"s.bench.v{i}" for i in range(n_vars)]
    basis = Basis.rbf(cols, {c: (0.0, 1.0) for c in cols}, n_rbf)
    p = basis.n_basis
    demos = trajectories(rng, args.demos, args.steps, n_vars)
    bands = [basis.band(X) for X in demos]
    acts = [rng.normal(size=(args.steps, 2)) for _ in demos]
    r = segment_rewards(args.steps)
    n_samples = args.demos * args.steps

    def fit(method: str, which=None) -> Stats:
        if method == "packed":       # as the map does (fitting.demo, fitting.mapreduce)
            packed = None
            for (c, v), a in zip(which or bands, acts):
                s = Packed(*batch_stats_live(c, v, p, a, r, RHO), p)
                packed = s if packed is None else add_packed(packed, s)
            return packed.unpacked()
        total = Stats.zeros(p, 2)
        for (c, v), a in zip(which or bands, acts):
            total.add(batch_stats(c, v, p, a, r, RHO, method))
        return total

    Phi0 = basis.dense(demos[0])
    n_lit = min(args.steps, 100)
    timings: dict[str, list[float]] = {"literal": [], **{m: [] for m in METHODS}}
    for _ in range(args.repeats):     # interleaved: a load change hits every method alike
        timings["literal"].append(median_time(lambda: sequential_stats(
            Phi0[:n_lit], acts[0][:n_lit], r[:n_lit], RHO), 1) / n_lit)
        for m in METHODS:
            timings[m].append(median_time(lambda m=m: fit(m), 1) / n_samples)
    us = {k: 1e6 * float(np.median(v)) for k, v in timings.items()}
    ref = solve(fit("dense"), 1e-8)
    live = np.mean([len(live_columns(c, v, p)) for c, v in bands])
    print(f"\n{n_vars} variables x {basis.n_per_var[0]} RBFs + 1 = {p} functions; "
          f"{args.demos} demonstrations x {args.steps} samples; {live:.0f} functions live per "
          f"demonstration on average, at most {basis.band_width} per variable per sample")
    for k, label in (("literal", "(a) literal per-sample loop"),
                     ("dense", "(b) dense matrix products"),
                     ("banded", "(c) blocked banded"),
                     ("live", "(d) live functions (default)"),
                     ("packed", "(e) live, packed, as select sums")):
        print(f"  {label:32s} {us[k]:8.2f} us/sample  dense / this {us['dense'] / us[k]:5.2f}")
    for m in ("banded", "live", "packed"):
        e = solve(fit(m), 1e-8).e_value
        print(f"  e_value {m} vs dense: {abs(e - ref.e_value) / abs(ref.e_value):.1e} relative")
    if trends:
        for n in args.trend_demos:
            f, t = trend_ratio(basis, n, args)
            print(f"  {n:4d} demonstrations: fit + solve {f:.2f} us/sample; + per-step trends "
                  f"{t:.2f} us/sample: ratio {t / f:.2f}")
    return us


def trend_ratio(basis: Basis, n: int, args: argparse.Namespace) -> tuple[float, float]:
    """(fit + solve, fit with per-step trends) in us per sample, on n demonstrations."""
    rng = np.random.default_rng(n)
    p = basis.n_basis
    r = segment_rewards(args.steps)
    more = [basis.band(X) for X in trajectories(rng, n, args.steps, len(basis.columns))]
    acts = [rng.normal(size=(args.steps, 2)) for _ in more]
    live = np.flatnonzero(np.isin(np.arange(p), np.concatenate(
        [live_columns(c, v, p) for c, v in more])))

    def fit_solve() -> None:
        total = Stats.zeros(p, 2)
        for (c, v), a in zip(more, acts):
            total.add(batch_stats(c, v, p, a, r, RHO, "live"))
        solve(total, 1e-8, with_rank=False)

    def with_trends() -> None:
        fit_solve()
        acc = TrendAccumulator(args.steps, p, segment_rewards(args.steps), live)
        for c, v in more:
            acc.add_demo(c, v, r, RHO)
        acc.errors(RHO, 1e-8)

    reps = max(1, args.repeats // 2)
    t_fit, t_tr = [], []
    for _ in range(reps):
        t_fit.append(median_time(fit_solve, 1))
        t_tr.append(median_time(with_trends, 1))
    return (1e6 * float(np.median(t_fit)) / (n * args.steps),
            1e6 * float(np.median(t_tr)) / (n * args.steps))


SELECT_BOUND_S = 6.0   # issue 31: select at 20 demonstrations, trends and bootstrap included


def adopt_orphans() -> bool:
    """Make this process the subreaper of its descendants (Linux prctl
    PR_SET_CHILD_SUBREAPER): a fork server's workers, orphaned when the command exits, are
    then reaped here and their CPU time counted in RUSAGE_CHILDREN. False where unsupported."""
    import ctypes

    try:
        return ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def reap_all() -> None:
    """Wait for every descendant left (the fork server and its workers) to exit."""
    while True:
        try:
            os.waitpid(-1, 0)
        except ChildProcessError:
            return


def timed(cmd: list[str], env: dict, cwd: str | None = None) -> tuple[float, float, str | None]:
    """(wall s until the command exits, CPU s of it and every process it left, error)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env, cwd=cwd)
    wall = time.perf_counter() - t
    reap_all()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return wall, cpu, (f"exit {out.returncode}: {out.stderr[-300:]}" if out.returncode
                       else None)


def select_wall(args: argparse.Namespace) -> None:
    """Median wall time (and CPU time, every process it started included) of `sas-pipe
    select COPY --workers W --force`, as a user runs it, on a copy of RUN (its selection is
    not touched); the bound is for 20 demonstrations on 2 idle cores. With --against, the
    other code's alternately, on a copy of its own."""
    import tempfile

    exe = shutil.which("sas-pipe") or "sas-pipe"
    n_demos = len(list((args.run / "features").glob("*.parquet")))
    counted = adopt_orphans()
    runs = {"this": ([exe], USER_ENV, None)}
    if args.against is not None:
        other = dict(USER_ENV, PYTHONPATH=str(args.against.resolve()))
        # run from a neutral folder, so that the repository root does not shadow DIR
        runs["against"] = ([sys.executable, "-m", "sas_pipe.cli"], other, tempfile.gettempdir())
    walls: dict[str, list[float]] = {k: [] for k in runs}
    cpus: dict[str, list[float]] = {k: [] for k in runs}
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench-select-") as tmp:
        copies = {}
        for k in runs:
            copies[k] = Path(tmp) / k / args.run.name
            shutil.copytree(args.run, copies[k], ignore=shutil.ignore_patterns("selection"))
        for _ in range(args.run_repeats):
            for k, (cmd, env, cwd) in runs.items():     # alternated: load hits both alike
                wall, cpu, err = timed([*cmd, "select", str(copies[k]), "--workers",
                                        str(args.workers), "--force", "-q"], env, cwd)
                if err:
                    print(f"  sas-pipe select ({k}) failed ({err})")
                    return
                walls[k].append(wall)
                cpus[k].append(cpu)
    load = os.getloadavg()[0]
    bound = (f"bound {SELECT_BOUND_S:.0f} s at 20 demonstrations on 2 idle cores (load below "
             "0.5)")
    med = float(np.median(walls["this"]))
    verdict = ("within" if med <= SELECT_BOUND_S else "over") if n_demos == 20 \
        else f"not comparable: {n_demos} demonstrations"
    who = "" if counted else " (the command's children only: no subreaper here)"
    print(f"\nsas-pipe select RUN --workers {args.workers} --force, {n_demos} demonstrations "
          f"({args.run}, on a copy): median {med:.2f} s wall of "
          f"{args.run_repeats} ({', '.join(f'{t:.2f}' for t in walls['this'])}), median "
          f"{np.median(cpus['this']):.2f} s CPU with every process it started{who}; load "
          f"{load_before:.1f} before, {load:.1f} after; {bound}: {verdict}")
    if "against" in runs:
        om = float(np.median(walls["against"]))
        print(f"  against {args.against}: median {om:.2f} s wall "
              f"({', '.join(f'{t:.2f}' for t in walls['against'])}), "
              f"{np.median(cpus['against']):.2f} s CPU; this / against: wall "
              f"{med / om:.2f}, CPU {np.median(cpus['this']) / np.median(cpus['against']):.2f}")


def main() -> None:
    args = ARGS
    print(f"load {os.getloadavg()[0]:.1f} (uptime)")
    print(f"benchmarks/select.py  (BLAS threads: {args.threads}; "
          f"command: python benchmarks/select.py {' '.join(sys.argv[1:])})")
    if args.run is not None and args.run_only:
        select_wall(args)
        return
    shapes = [(4, 200, True), (8, 200, True)] + [(n, n * m, False) for n, m in LIBRARY_SHAPES]
    worst = {"live": float("inf"), "packed": float("inf")}
    at_4x50 = {}
    for n_vars, n_rbf, trends in shapes:
        us = speed(n_vars, n_rbf, args, trends)
        for k, low in worst.items():
            worst[k] = min(low, us["dense"] / us[k])
            if n_vars == 4:
                at_4x50[k] = us["dense"] / us[k]
    print()
    for k, label in (("live", "live (d)"), ("packed", "live, packed (e), as select runs it")):
        print(f"{label} vs dense: at least {worst[k]:.2f}x at every shape (bound: 1, never "
              f"slower); {at_4x50[k]:.2f}x at 4 x 50 (bound: 5)")
    if args.run is not None:
        select_wall(args)
    print(f"\nbenchmark peak RSS: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()

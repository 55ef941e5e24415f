"""Where a user waits for `sas-pipe run`: the README Quickstart on a fresh directory, and a rerun
on a finished run (issue 31), each against its bound, optionally before/after another tree.

    python benchmarks/quickstart.py fresh [--demos 10] [--repeats 1]
    python benchmarks/quickstart.py rerun RUN [--repeats 5]
    ... [--before-src DIR] [--before-args="--workers 1"] [--args="..."]

fresh: `sas-pipe run` into a new temp directory, from nothing (record included). rerun: RUN
(its logs at least) is copied once per variant and finished there by one untimed `sas-pipe
run`; then `sas-pipe run` is timed again on each copy, which must write nothing: every file's
bytes and modification time are compared before and after each rerun.

--before-src DIR: also time the sas_pipe tree in DIR (a `git archive` of an older commit, say;
its `sas_pipe/data` must resolve, e.g. a symlink to its data/), alternating with this tree's
run by run so that both see the same load. Prints, per variant, the median wall and CPU time
(user + sys, of the `sas-pipe` process and its workers), the ratio after/before and the bound;
for fresh runs with both variants, whether the selections are byte-identical.

Runs the command line, so it imports nothing of sas_pipe: the figures are what a user waits.
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, benchmarks/ is sys.path[0], and its select.py would shadow the standard
# library's select (which subprocess imports).
if sys.path and Path(sys.path[0] or ".").resolve() == Path(__file__).resolve().parent:
    sys.path[0] = str(Path(__file__).resolve().parents[1])

import argparse
import hashlib
import os
import resource
import shlex
import shutil
import statistics
import subprocess
import tempfile
import time

BOUNDS_S = {"fresh": 100.0, "rerun": 5.0}     # issue 31, on 2 idle cores
SELECTION_FILES = ("selection.parquet", "fits.parquet", "trends.parquet")


def sas_pipe(args: list[str], src: Path | None) -> tuple[float, float, str]:
    """Run `sas-pipe ARGS` (of the tree `src`, else the installed one): (wall s, CPU s, output)."""
    env = dict(os.environ, RERUN_ANALYTICS="0")
    if src is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(src), env.get("PYTHONPATH", "")]).rstrip(
            os.pathsep)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", "from sas_pipe.cli import main; main()",
                           *args], check=False, env=env, capture_output=True, text=True,
                          cwd=tempfile.gettempdir())   # not a checkout: `-c` puts cwd first
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"sas-pipe {' '.join(args)} failed ({proc.returncode}):\n"
                         f"{proc.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc.stdout


def snapshot(run: Path) -> dict[str, tuple[str, int]]:
    """Every file under `run`: (SHA-256 of its bytes, modification time in ns)."""
    out = {}
    for p in sorted(run.rglob("*")):
        if p.is_file():
            with open(p, "rb") as f:
                out[str(p.relative_to(run))] = (hashlib.file_digest(f, "sha256").hexdigest(),
                                                p.stat().st_mtime_ns)
    return out


LOCK_FILE = ".lock"   # the run lock (sas_pipe.runlock): every command takes it, not an output


def changed(before: dict, after: dict) -> tuple[list[str], list[str]]:
    """(files whose bytes changed, appeared or went; files rewritten with the same bytes)."""
    keys = sorted((before.keys() | after.keys()) - {LOCK_FILE})
    content = [k for k in keys if (before.get(k) or ("",))[0] != (after.get(k) or ("",))[0]]
    mtime = [k for k in keys if k not in content and before[k][1] != after[k][1]]
    return content, mtime


def report(kind: str, times: dict[str, list[tuple[float, float]]]) -> None:
    bound = BOUNDS_S[kind]
    medians = {}
    for name, runs in times.items():
        wall = statistics.median(w for w, _ in runs)
        cpu = statistics.median(c for _, c in runs)
        medians[name] = wall
        print(f"{kind} {name:>6}: median {wall:7.2f} s wall, {cpu:7.2f} s CPU over {len(runs)} "
              f"run(s) [{', '.join(f'{w:.2f}' for w, _ in runs)}]; bound {bound:g} s: "
              f"{'met' if wall <= bound else 'NOT met'}")
    if "before" in medians:
        print(f"{kind} after/before: {medians['after'] / medians['before']:.3f} "
              f"({medians['before'] / medians['after']:.2f}x faster)")
    print(f"load average now: {os.getloadavg()[0]:.2f} (the bounds are for an idle machine, "
          "load < 0.5)")


def variants(args) -> list[tuple[str, Path | None, list[str]]]:
    out = [("after", None, shlex.split(args.args))]
    if args.before_src is not None:
        out.insert(0, ("before", args.before_src.resolve(), shlex.split(args.before_args)))
    return out


def fresh(args) -> None:
    times: dict[str, list[tuple[float, float]]] = {}
    kept: dict[str, Path] = {}
    with tempfile.TemporaryDirectory(prefix="sas-quickstart-") as tmp:
        for i in range(args.repeats):
            for name, src, extra in variants(args):
                run = Path(tmp) / f"{name}-{i}"
                wall, cpu, _ = sas_pipe(["run", str(run), "--demos", str(args.demos), "-q",
                                         *extra], src)
                times.setdefault(name, []).append((wall, cpu))
                print(f"  {name} #{i + 1}: {wall:.2f} s wall, {cpu:.2f} s CPU", flush=True)
                kept[name] = run
        report("fresh", times)
        if "before" in kept:
            same = [f for f in SELECTION_FILES
                    if (kept["before"] / "selection" / f).read_bytes()
                    == (kept["after"] / "selection" / f).read_bytes()]
            print(f"selection byte-identical before/after: {len(same)} of "
                  f"{len(SELECTION_FILES)} ({', '.join(same) or 'none'})")


def rerun(args) -> None:
    times: dict[str, list[tuple[float, float]]] = {}
    with tempfile.TemporaryDirectory(prefix="sas-rerun-") as tmp:
        runs = {}
        for name, src, extra in variants(args):
            run = Path(tmp) / name
            shutil.copytree(args.run, run, symlinks=True)
            wall, _, _ = sas_pipe(["run", str(run), "-q", *extra], src)   # finish it: untimed
            print(f"  {name}: finished the copy in {wall:.2f} s (untimed)", flush=True)
            runs[name] = run
        touched: dict[str, tuple[set[str], set[str]]] = {}
        for i in range(args.repeats):
            for name, src, extra in variants(args):
                before = snapshot(runs[name])
                wall, cpu, _ = sas_pipe(["run", str(runs[name]), "-q", *extra], src)
                content, mtime = changed(before, snapshot(runs[name]))
                seen = touched.setdefault(name, (set(), set()))
                seen[0].update(content)
                seen[1].update(mtime)
                times.setdefault(name, []).append((wall, cpu))
                print(f"  {name} #{i + 1}: {wall:.2f} s wall, {cpu:.2f} s CPU", flush=True)
        report("rerun", times)
        for name, (content, mtime) in touched.items():
            n = len(before)
            print(f"rerun {name:>6}: of {n} files, {len(content)} with other bytes"
                  + (f" ({', '.join(sorted(content)[:6])}{', ...' if len(content) > 6 else ''})"
                     if content else "")
                  + f", {len(mtime)} rewritten with the same bytes"
                  + (f" ({', '.join(sorted(mtime)[:6])})" if mtime else ""))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="kind", required=True)
    f = sub.add_parser("fresh", help="the Quickstart: sas-pipe run on a new directory")
    f.add_argument("--demos", type=int, default=10)
    r = sub.add_parser("rerun", help="sas-pipe run again on a finished run (a copy of RUN)")
    r.add_argument("run", type=Path, help="a run directory (its logs/ at least)")
    for p in (f, r):
        p.add_argument("--repeats", type=int, default=1 if p is f else 5)
        p.add_argument("--args", default="", help="more sas-pipe run options for this tree")
        p.add_argument("--before-src", type=Path, default=None,
                       help="a sas_pipe source tree to time too, alternating with this one")
        p.add_argument("--before-args", default="",
                       help='its sas-pipe run options (the old default: "--workers 1")')
    args = ap.parse_args()
    (fresh if args.kind == "fresh" else rerun)(args)


if __name__ == "__main__":
    main()

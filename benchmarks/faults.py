"""Fault injection over featurize, select, report and evaluate (issue 30, "Must show").

Builds one small clean run (3 demonstrations, seeds 11-13, and 2 held-out ones for evaluate)
with the command line, then, for each injection, copies it fresh, damages one file (bytes
flipped, replaced with random bytes, or the file truncated, at a random offset: a log, an
attachment inside a log, a feature table, or the manifest), runs one stage on the copy as a
user would (`sas-pipe STAGE ...` in a subprocess) and judges the result against one oracle:

- the stage exits 0 and every output it writes equals the clean run's; or
- it exits non-zero, every stderr line is one `error: ...` line, one of them names the
  damaged item (its file name or demonstration id), and every healthy item's output equals
  the clean run's (select: the selection over the tables it kept, computed cleanly;
  evaluate: the clean run's rows of the rollouts that ran).

Counted: tracebacks, signal deaths, silent differences (an output differing from the clean
run's without a line naming the damage), unnamed failures. Not in the test suite; about 10
to 15 minutes on 2 cores for the default 220 injections.

    python benchmarks/faults.py --work /tmp/faults-bench [--injections 220] [--jobs 2]

Uses only the command line and public API (sas_pipe.artifacts for the clean comparisons).
"""

from __future__ import annotations

import sys
from pathlib import Path

# benchmarks/select.py would shadow the standard library's `select` (subprocess imports it)
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import collections
import concurrent.futures as cf
import json
import os
import random
import re
import shutil
import subprocess
import time

SELECT_ARGS = ["--no-trends", "--bootstrap", "0"]
REPORT_ARGS = ["--no-figures"]
STAGES = ("featurize", "select", "report", "evaluate")
MODES = ("flip", "random", "truncate")


def sas_pipe(*args: object, timeout: float = 900) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("SAS_PIPE_DEBUG", None)     # the user's view: no tracebacks asked for
    return subprocess.run([sys.executable, "-m", "sas_pipe.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=env,
                          check=False)


def must(done: subprocess.CompletedProcess, what: str) -> None:
    if done.returncode != 0:
        raise SystemExit(f"building the clean run: {what} failed:\n{done.stderr}")


def evaluate_args(segment: str) -> list[str]:
    return ["--heldout", "2", "--segments", segment, "--horizon", "0.3", "--spaces", "chosen"]


def build_base(base: Path) -> dict:
    """The clean run (made once; reused by later invocations with the same --work)."""
    info_file = base / "bench.json"
    if info_file.is_file():
        return json.loads(info_file.read_text())
    shutil.rmtree(base, ignore_errors=True)
    t0 = time.perf_counter()
    must(sas_pipe("record", base, "--demos", "3", "--seed", "11", "-w", "2", "-q"), "record")
    must(sas_pipe("featurize", base, "-w", "2", "-q"), "featurize")
    must(sas_pipe("select", base, *SELECT_ARGS, "-q"), "select")
    import polars as pl

    from sas_pipe.artifacts.selection import load_selection

    sel = load_selection(base).filter(pl.col("selected"))
    chosen = set(sel["segment"].to_list())
    segment = next(s for s in ("turn", "reposition", "grasp", "approach", "push", "traverse")
                   if s in chosen)
    must(sas_pipe("evaluate", base, *evaluate_args(segment), "-w", "2", "-q"), "evaluate")
    # last: its summary includes evaluate's results, as a report made again on the run does
    must(sas_pipe("report", base, *REPORT_ARGS, "-q"), "report")
    info = {"segment": segment, "build_s": time.perf_counter() - t0}
    info_file.write_text(json.dumps(info))
    return info


# --- what each stage writes, for the comparisons ----------------------------------------------
def outputs(run: Path, stage: str) -> dict[str, object]:
    """The stage's outputs that must equal a clean run's (by name)."""
    import polars as pl

    if stage == "featurize":
        return {p.name: p.read_bytes() for p in sorted((run / "features").glob("*.parquet"))
                if p.is_file()}
    if stage == "select":
        d = run / "selection"
        return {f: (d / f).read_bytes() for f in ("selection.parquet", "fits.parquet")
                if (d / f).is_file()}
    if stage == "report":   # the .rrd holds recording ids and times: the summary is compared
        p = run / "report" / "summary.md"
        # the run's own path (a copy's summary names the run it was copied from)
        return {"summary.md": re.sub(r"`/[^`]*`", "`PATH`", p.read_text())
                if p.is_file() else None}
    p = run / "evaluate" / "evaluation.parquet"
    if not p.is_file():
        return {}
    df = pl.read_parquet(p).drop("wall_s")
    return {"/".join(map(str, (r["demo_id"], r["segment"], r["abstraction"]))):
            json.dumps(r, sort_keys=True, default=str) for r in df.iter_rows(named=True)}


class Oracle:
    """The clean run's outputs, and select's over subsets of the tables (made on demand).

    `before[stage]`: what the run holds before the stage runs again (what a failed stage must
    leave); `clean[stage]`: what the stage writes when run again on an undamaged copy (what a
    successful one must write). Both are measured, not assumed: a stage that is not
    deterministic on clean input would show here as a clean run differing from itself."""

    def __init__(self, base: Path, work: Path, info: dict):
        self.base, self.work = base, work
        self.before = {s: outputs(base, s) for s in STAGES}
        self.clean = {}
        for stage in STAGES:
            run = work / f"clean-{stage}"
            shutil.rmtree(run, ignore_errors=True)
            shutil.copytree(base, run, symlinks=True)
            done = sas_pipe(stage, run, *stage_args(stage, info), "-q")
            if done.returncode != 0:
                raise SystemExit(f"{stage} on a clean copy failed:\n{done.stderr}")
            self.clean[stage] = outputs(run, stage)
            shutil.rmtree(run, ignore_errors=True)
        self.deterministic = {s: self.clean[s] == self.before[s] for s in STAGES}
        self._subsets: dict[tuple[str, ...], dict] = {}

    def selection_over(self, tables: tuple[str, ...]) -> dict:
        if tables not in self._subsets:
            d = self.work / f"subset-{len(self._subsets)}"
            shutil.rmtree(d, ignore_errors=True)
            (d / "features").mkdir(parents=True)
            for t in tables:
                shutil.copy(self.base / "features" / t, d / "features")
            done = sas_pipe("select", d, *SELECT_ARGS, "-q")
            self._subsets[tables] = outputs(d, "select") if done.returncode == 0 else {}
            shutil.rmtree(d, ignore_errors=True)
        return self._subsets[tables]


# --- the injections -----------------------------------------------------------------------------
def targets(base: Path, stage: str) -> list[tuple[str, str]]:
    """(kind, path relative to the run) a fault in `stage`'s inputs can hit."""
    logs = sorted(p.name for p in (base / "logs").glob("*.mcap"))
    tables = sorted(p.name for p in (base / "features").glob("*.parquet"))
    held = sorted(p.name for p in (base / "evaluate" / "logs").glob("*.mcap"))
    out = [("manifest", "manifest.json")]
    if stage in ("featurize", "select", "report"):
        out += [("log", f"logs/{n}") for n in logs] + [("table", f"features/{n}")
                                                       for n in tables]
    if stage == "featurize":
        out += [("attachment", f"logs/{n}") for n in logs]
    if stage == "evaluate":
        out += [(k, f"evaluate/logs/{n}") for n in held for k in ("log", "attachment")]
    return out


def attachment_span(path: Path, rng: random.Random) -> tuple[int, int]:
    """(offset, length) of a random start-state attachment's data in MCAP file `path`."""
    from mcap.reader import make_reader

    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    states = [i for i in summary.attachment_indexes if i.name.startswith("state/")]
    i = rng.choice(states)
    start = (i.offset + 9 + 16 + 4 + len(i.name.encode()) + 4 + len(i.media_type.encode()) + 8)
    return start, i.data_size


def damage(path: Path, kind: str, mode: str, rng: random.Random) -> str:
    data = bytearray(path.read_bytes())
    if kind == "attachment":
        lo, n = attachment_span(path, rng)
        at = lo + rng.randrange(max(1, n - 64))
    else:
        at = rng.randrange(len(data))
    if mode == "truncate":
        del data[at:]
        what = f"truncated at {at}"
    else:
        n = min(64, len(data) - at)
        new = (bytes(b ^ 0xFF for b in data[at:at + n]) if mode == "flip"
               else bytes(rng.randrange(256) for _ in range(n)))
        if new == bytes(data[at:at + n]):
            new = bytes(b ^ 0x01 for b in new)
        data[at:at + n] = new
        what = f"{n} bytes {'flipped' if mode == 'flip' else 'replaced'} at {at}"
    path.write_bytes(bytes(data))
    return what


def stage_args(stage: str, info: dict) -> list[str]:
    return {"featurize": [], "select": SELECT_ARGS, "report": REPORT_ARGS,
            "evaluate": evaluate_args(info["segment"])}[stage]


def judge(stage: str, run: Path, done: subprocess.CompletedProcess, target: str,
          oracle: Oracle) -> str:
    """One of: ok-same, ok-failed, traceback, signal, silent-difference, unnamed-failure,
    not-one-line."""
    if "Traceback" in done.stderr:
        return "traceback"
    if done.returncode < 0 or done.returncode > 128 and done.returncode != 130:
        return "signal"
    got, clean, before = outputs(run, stage), oracle.clean[stage], oracle.before[stage]
    if done.returncode == 0:
        return "ok-same" if got == clean else "silent-difference"
    lines = [ln for ln in done.stderr.strip().splitlines() if ln.strip()]
    if not lines or not all(ln.startswith("error: ") for ln in lines):
        return "not-one-line"
    name = Path(target).name
    names = {name} if name == "manifest.json" else {name, Path(name).stem}
    if not any(n in ln for ln in lines for n in names):
        return "unnamed-failure"
    stem = Path(name).stem
    if done.returncode != 4:   # the stage failed as a whole: it must have left the run as it was
        return "ok-failed" if got == before else "silent-difference"
    if stage == "featurize":
        healthy = {k: v for k, v in got.items() if Path(k).stem != stem}
        want = {k: v for k, v in clean.items() if Path(k).stem != stem}
        return "ok-failed" if healthy == want else "silent-difference"
    if stage == "select":
        summary = json.loads((run / "selection" / "selection.json").read_text())
        kept = tuple(sorted(summary["files"]))
        return "ok-failed" if got == oracle.selection_over(kept) else "silent-difference"
    if stage == "evaluate":   # the rollouts that ran equal the clean run's; the others failed
        if got == before:      # nothing ran: nothing written
            return "ok-failed"
        bad = {k for k, v in got.items() if clean.get(k) != v}
        return "ok-failed" if not bad else "silent-difference"
    return "ok-failed" if got == before else "silent-difference"   # report: the old one kept


def one(i: int, stage: str, kind: str, rel: str, mode: str, seed: int, base: Path, work: Path,
        info: dict, oracle: Oracle) -> dict:
    rng = random.Random(seed)
    run = work / f"inj-{i:04d}"
    shutil.rmtree(run, ignore_errors=True)
    shutil.copytree(base, run, symlinks=True)
    what = damage(run / rel, kind, mode, rng)
    t0 = time.perf_counter()
    done = sas_pipe(stage, run, *stage_args(stage, info), "-q")
    verdict = judge(stage, run, done, rel, oracle)
    shutil.rmtree(run, ignore_errors=True)
    return {"i": i, "stage": stage, "target": f"{kind}:{rel}", "damage": what,
            "exit": done.returncode, "verdict": verdict, "wall_s": time.perf_counter() - t0,
            "stderr": done.stderr.strip().splitlines()[:3]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("/tmp/sas-pipe-faults"))
    ap.add_argument("--injections", type=int, default=220)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    base = args.work / "base"
    info = build_base(base)
    oracle = Oracle(base, args.work, info)
    rng = random.Random(args.seed)
    plan = []
    for i in range(args.injections):
        stage = STAGES[i % len(STAGES)]
        kind, rel = rng.choice(targets(base, stage))
        plan.append((i, stage, kind, rel, rng.choice(MODES), rng.randrange(2 ** 32)))
    t0 = time.perf_counter()
    results = []
    with cf.ThreadPoolExecutor(args.jobs) as pool:
        futs = [pool.submit(one, *p, base, args.work, info, oracle) for p in plan]
        for fut in cf.as_completed(futs):
            r = fut.result()
            results.append(r)
            if not r["verdict"].startswith("ok"):
                print(json.dumps(r), flush=True)
    results.sort(key=lambda r: r["i"])
    (args.work / "results.json").write_text(json.dumps(results, indent=1))
    counts = collections.Counter(r["verdict"] for r in results)
    by_stage = {s: dict(collections.Counter(r["verdict"] for r in results if r["stage"] == s))
                for s in STAGES}
    print(json.dumps({"injections": len(results), "wall_s": round(time.perf_counter() - t0),
                      "clean_rerun_equals_clean_run": oracle.deterministic,
                      "tracebacks": counts["traceback"], "signal_deaths": counts["signal"],
                      "silent_differences": counts["silent-difference"],
                      "unnamed_failures": counts["unnamed-failure"],
                      "not_one_line": counts["not-one-line"], "ok_same": counts["ok-same"],
                      "ok_failed": counts["ok-failed"], "by_stage": by_stage}, indent=1))


if __name__ == "__main__":
    main()

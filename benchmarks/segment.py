"""Score `sas-pipe segment` against the recorded labels, and time it.

    python benchmarks/segment.py RUN [--tolerance 5]     # RUN has features/ and segmentation/
    python benchmarks/segment.py RUN --cost [--out DIR]  # timings (docs/segment.md, "Cost")
    python benchmarks/segment.py RUN --recorded-selection RECORDED_RUN   # select --segments auto

Scoring: the recorded boundaries of a demonstration are the steps where `segment_index`
changes (five for the door task); the detected ones are the start_step of every detected
segment after the first. A recorded boundary is found when a detected one lies within
+-tolerance control steps (each detected boundary is matched at most once, nearest first);
recall = found / recorded, precision = matched detected / detected. A recorded segment "maps to
one skill" in a demonstration when one skill name covers >= 75% of its steps and that name is
the one most demonstrations give that recorded segment; a demonstration passes when all its
recorded segments do, with distinct names.

--recorded-selection RECORDED_RUN: RUN's selection made with `--segments auto` against
RECORDED_RUN's on the recorded segments: for each recorded segment, the space chosen for the
skill most of its steps carry, against the space chosen for it directly.

The figure of detected against recorded boundaries, every demonstration: `sas-pipe report RUN
--segments auto` (RUN/report/figures/segments.png).

(The precision against the demonstrator's phase changes, `--conditions`, and the merge's Bayes
factors, `--merge-bf`, were one-off measurements: studies/segment_strength.)
"""

from __future__ import annotations

import sys
from pathlib import Path

# benchmarks/select.py would shadow the standard library's `select` (subprocess imports it).
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import json
import resource
import shutil
import subprocess
import time
from collections import Counter

import numpy as np
import polars as pl

from sas_pipe.artifacts.features import feature_tables
from sas_pipe.artifacts.segments import load_segments
from sas_pipe.artifacts.selection import load_selection


def recorded(run: Path) -> dict[str, pl.DataFrame]:
    """Every feature table's recorded labels, by demonstration."""
    out = {}
    for p in feature_tables(run):
        df = pl.read_parquet(p, columns=["demo_id", "step", "segment", "segment_index"])
        out[df["demo_id"][0]] = df.sort("step")
    return out


def match(truth: list[int], found: list[int], tol: int) -> tuple[list[int | None], int]:
    """For each recorded boundary its signed error (None if missed); matched detections."""
    pairs = sorted((abs(f - t), i, j) for i, t in enumerate(truth) for j, f in enumerate(found)
                   if abs(f - t) <= tol)
    err: list[int | None] = [None] * len(truth)
    used: set[int] = set()
    for _, i, j in pairs:
        if err[i] is None and j not in used:
            err[i], _ = found[j] - truth[i], used.add(j)
    return err, len(used)


def score(run: Path, tol: int) -> None:
    rec = recorded(run)
    seg = load_segments(run)
    rows, n_found, n_det, n_truth = [], 0, 0, 0
    extra_where: Counter = Counter()
    extra_rows = []
    for demo, df in rec.items():
        idx = df["segment_index"].to_numpy()
        names = df["segment"].to_numpy()
        cut = [int(c) for c in np.flatnonzero(np.diff(idx)) + 1]
        truth = [int(df["step"][c]) for c in cut]
        mine = seg.filter(pl.col("demo_id") == demo).sort("start_step")
        found = mine["start_step"].to_list()[1:]
        err, used = match(truth, found, tol)
        n_truth += len(truth)
        n_found += sum(e is not None for e in err)
        n_det += len(found)
        n_extra = len(found) - used
        starts = [0] + truth
        for f in found:  # which recorded segment each unmatched detection falls in
            if all(abs(f - t) > tol for t in truth):
                inside = str(names[min(f, len(names) - 1)])
                extra_where[inside] += 1
                k = int(np.searchsorted(starts, f, side="right")) - 1
                end = (starts + [len(names)])[k + 1]
                extra_rows.append({"inside": inside, "after_start": f - starts[k],
                                   "before_end": end - f})
        for k, c in enumerate(cut):
            nearest = min((f - truth[k] for f in found), key=abs, default=None)
            rows.append({"demo_id": demo, "boundary": f"{names[c - 1]}->{names[c]}",
                         "error": err[k], "nearest": nearest, "extra_in_demo": n_extra})
    table = pl.DataFrame(rows)
    print(f"recall {n_found}/{n_truth} = {n_found / max(n_truth, 1):.1%} within +-{tol} steps; "
          f"precision {n_found}/{n_det} = {n_found / max(n_det, 1):.1%} "
          f"(matched detections / detections)")
    print("\nper boundary (error = detected - recorded, control steps; nearest = the closest "
          "detection even outside the tolerance):")
    summary = table.group_by("boundary", maintain_order=True).agg(
        pl.col("error").is_not_null().sum().alias("found"), pl.len().alias("demos"),
        pl.col("error").abs().median().alias("median_abs_err"),
        pl.col("error").abs().max().alias("max_abs_err"),
        pl.col("nearest").abs().median().alias("median_abs_nearest"))
    _print(summary)
    print("\nunmatched detections by the recorded segment they fall in:",
          dict(sorted(extra_where.items())))
    if extra_rows:
        print("where in it (steps after the recorded segment's start; consistent offsets across "
              "demonstrations mean a fixed phase of the demonstrator's controller):")
        q = [pl.len().alias("n")]
        for c in ("after_start", "before_end"):
            q += [pl.col(c).min().alias(f"{c}_min"), pl.col(c).median().alias(f"{c}_median"),
                  pl.col(c).max().alias(f"{c}_max")]
        _print(pl.DataFrame(extra_rows).group_by("inside", maintain_order=True).agg(q))
    print("\nper demonstration and boundary (error, or - when missed; nearest in brackets):")
    wide = table.with_columns(pl.when(pl.col("error").is_null())
                              .then(pl.format("- ({})", pl.col("nearest")))
                              .otherwise(pl.col("error").cast(pl.String)).alias("cell"))
    _print(wide.pivot(on="boundary", index="demo_id", values="cell"))
    skills(rec, seg)
    explain(run, tol, 0.05)


def explain(run: Path, tol: int, jump: float) -> None:
    """Are the detections that match no recorded boundary at switches of the demonstrator's
    controllers? A switch shows as a jump of some motor command level (m.*, scaled by its
    declared range) of more than `jump` in one step after at least `tol` steps without one (the
    onset of a new command; a bang-bang steering loop jumps every step and is one onset). If the
    unmatched detections sat at random steps, the share near an onset would be the share of all
    steps near one (the baseline)."""
    seg = load_segments(run)
    near_extra = n_extra = near_rec = n_rec = near_all = n_all = 0
    missed: list[dict] = []
    for p in feature_tables(run):
        df = pl.read_parquet(p).sort("step")
        meta = json.loads(pl.read_parquet_metadata(p)["sas_pipe.ranges"])
        cols = [c for c in df.columns if c.startswith("m.")]
        M = df.select(cols).to_numpy() / np.array([meta[c][1] - meta[c][0] for c in cols])
        big = np.flatnonzero(np.abs(np.diff(M, axis=0)).max(axis=1) > jump) + 1
        jumps = [j for i, j in enumerate(big) if i == 0 or j - big[i - 1] > tol]
        T = df.height
        near = np.zeros(T, dtype=bool)
        for j in jumps:
            near[max(0, j - tol):j + tol + 1] = True
        idx = df["segment_index"].to_numpy()
        truth = list(np.flatnonzero(np.diff(idx)) + 1)
        found = seg.filter(pl.col("demo_id") == df["demo_id"][0]).sort("start_step")[
            "start_step"].to_list()[1:]
        for f in found:
            if all(abs(f - t) > tol for t in truth):
                n_extra += 1
                near_extra += bool(near[f])
        names = df["segment"].to_numpy()
        for t in truth:  # a missed boundary: is its nearest detection at a command onset?
            if found and all(abs(f - t) > tol for f in found):
                f = min(found, key=lambda x: abs(x - t))
                on = [j for j in jumps if abs(j - f) <= 1]
                col = cols[int(np.abs(M[on[0]] - M[on[0] - 1]).argmax())] if on else None
                missed.append({"boundary": f"{names[t - 1]}->{names[t]}",
                               "detected_minus_recorded": f - t,
                               "onset_within_1_step_of_detection": col})
        n_rec += len(truth)
        near_rec += int(sum(near[t] for t in truth))
        n_all += T
        near_all += int(near.sum())
    print(f"\ncommand onsets (a jump > {jump:g} of the declared range in one step after {tol} "
          f"quiet steps), within +-{tol} steps:")
    print(f"  unmatched detections near an onset: {near_extra}/{n_extra} = "
          f"{near_extra / max(n_extra, 1):.0%}")
    print(f"  recorded boundaries near an onset:  {near_rec}/{n_rec} = "
          f"{near_rec / max(n_rec, 1):.0%}")
    print(f"  all steps near an onset (baseline): {near_all}/{n_all} = "
          f"{near_all / max(n_all, 1):.0%}")
    if missed:
        print("missed recorded boundaries: the nearest detection, and the command whose onset "
              "lies within 1 step of it:")
        _print(pl.DataFrame(missed).group_by("boundary", "onset_within_1_step_of_detection")
               .agg(pl.len().alias("n"), pl.col("detected_minus_recorded").median()
                    .alias("median_offset")).sort("boundary"))


def skills(rec: dict[str, pl.DataFrame], seg: pl.DataFrame) -> None:
    dominant: dict[str, dict[str, tuple[str, float]]] = {}
    runs: dict[str, dict[str, tuple[str, ...]]] = {}   # the skills over each recorded segment
    for demo, df in rec.items():
        mine = seg.filter(pl.col("demo_id") == demo).sort("start_step")
        starts, names = mine["start_step"].to_numpy(), mine["skill"].to_numpy()
        k = np.searchsorted(starts, df["step"].to_numpy(), side="right") - 1
        lab = df.with_columns(pl.Series("skill", names[k]))
        dominant[demo], runs[demo] = {}, {}
        for name, g in lab.group_by("segment", maintain_order=True):
            top, count = Counter(g["skill"].to_list()).most_common(1)[0]
            dominant[demo][name[0]] = (top, count / g.height)
            # skills covering more than `tol` steps of it, in order (ignores boundary jitter)
            c = Counter(g["skill"].to_list())
            runs[demo][name[0]] = tuple(k for k in dict.fromkeys(g["skill"].to_list())
                                        if c[k] > 5)
    seg_names = list(next(iter(rec.values()))["segment"].unique(maintain_order=True))
    modal = {s: Counter(d[s][0] for d in dominant.values() if s in d).most_common(1)[0][0]
             for s in seg_names}
    ok = 0
    for d in dominant.values():
        good = all(s in d and d[s][0] == modal[s] and d[s][1] >= 0.75 for s in seg_names)
        ok += good and len({d[s][0] for s in seg_names if s in d}) == len(seg_names)
    loose = sum(all(s in d and d[s][0] == modal[s] for s in seg_names)
                for d in dominant.values())
    print(f"\nrecorded segment -> modal skill: {modal}")
    print(f"demonstrations where every recorded segment's most-covering skill is its modal skill "
          f"(no coverage bound): {loose}/{len(dominant)}")
    print(f"demonstrations where every recorded segment maps to one skill name (distinct, "
          f">= 75% coverage): {ok}/{len(dominant)}")
    modal_run = {s: Counter(r[s] for r in runs.values() if s in r).most_common(1)[0][0]
                 for s in seg_names}
    same = sum(all(r.get(s) == modal_run[s] for s in seg_names) for r in runs.values())
    print("recorded segment -> modal sequence of skills over it (> 5 steps each): "
          f"{ {s: list(v) for s, v in modal_run.items()} }")
    print(f"demonstrations where every recorded segment is covered by its modal sequence: "
          f"{same}/{len(runs)}")


def compare_selection(run: Path, recorded_run: Path) -> None:
    """select on the detected skills (RUN/selection, --segments auto) against select on the
    recorded segments (RECORDED_RUN/selection): for each recorded segment, the space chosen for
    the skill that most demonstrations give it, against the space chosen for it directly."""
    rec = recorded(run)
    seg = load_segments(run)
    votes: dict[str, Counter] = {}
    for demo, df in rec.items():
        mine = seg.filter(pl.col("demo_id") == demo).sort("start_step")
        k = np.searchsorted(mine["start_step"].to_numpy(), df["step"].to_numpy(),
                            side="right") - 1
        lab = df.with_columns(pl.Series("skill", mine["skill"].to_numpy()[k]))
        for name, g in lab.group_by("segment", maintain_order=True):
            votes.setdefault(name[0], Counter()).update(g["skill"].to_list())
    auto = load_selection(run).filter(pl.col("selected"))
    base = load_selection(recorded_run).filter(
        pl.col("selected"))
    chosen_auto = dict(zip(auto["segment"], auto["abstraction"]))
    chosen_rec = dict(zip(base["segment"], base["abstraction"]))
    same = 0
    print("\n| recorded segment | its skill (most steps) | chosen on recorded | chosen on auto |")
    print("| --- | --- | --- | --- |")
    for name, c in votes.items():
        skill = c.most_common(1)[0][0]
        a, r = chosen_auto.get(skill, "-"), chosen_rec.get(name, "-")
        same += a == r
        print(f"| {name} | {skill} | {r} | {a} |")
    print(f"same space in {same}/{len(votes)} recorded segments")


def _print(df: pl.DataFrame) -> None:
    with pl.Config(tbl_rows=200, tbl_cols=20, tbl_width_chars=200, tbl_hide_dataframe_shape=True,
                   tbl_hide_column_data_types=True):
        print(df)


def cost(run: Path, out: Path, scaling_only: bool = False, length: int | None = None,
         motor: str = "policy") -> None:
    """CPU time of the stage on one demonstration against length, particles and models, and
    wall time at 20 and 100 demonstrations with 1 and 2 workers (100 = the 20 tables under new
    ids)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from sas_pipe.engine import EngineConfig
    from sas_pipe.programs.library import load_library
    from sas_pipe.segment import SegmentConfig, segment

    paths = feature_tables(run)
    out.mkdir(parents=True, exist_ok=True)
    print("one demonstration (demo 0), one core: `segment` on a run of its table alone, in this "
          "process (the search, and the stage's read and write of one table):")
    print("| length (steps) | particles | models | motor | CPU seconds | us / (step x particle "
          "x model) |")
    print("| ---: | ---: | ---: | --- | ---: | ---: |")
    lib = load_library(None)
    full = pl.read_parquet(paths[0])
    meta = pl.read_parquet_metadata(paths[0])
    cases = [(L, 30, 20, "policy") for L in (200, 400, 800)]
    cases += [(800, K, 20, "policy") for K in (10, 60)]
    cases += [(800, 30, Q, "policy") for Q in (5, 10)] + [(800, 30, 20, "none")]
    for L, K, Q, mode in [] if scaling_only else cases:
        one = out / f"len{L}"
        shutil.rmtree(one, ignore_errors=True)
        (one / "features").mkdir(parents=True)
        full.head(L).write_parquet(one / "features" / paths[0].name, metadata=meta)
        libfile = out / f"lib{Q}.toml"
        libfile.write_text("".join(
            f'[[abstraction]]\nname = "{a.name}"\nsensors = {list(a.sensors)!r}\n'
            f'motor = "{a.motor}"\n\n'.replace("'", '"') for a in lib.abstractions[:Q]))
        cfg = SegmentConfig(abstractions=libfile, max_particles=K, motor=mode)
        t0 = time.process_time()
        segment(one, cfg, EngineConfig(workers=1, progress=False))
        dt = time.process_time() - t0
        print(f"| {L} | {K} | {Q} | {mode} | {dt:.2f} | {dt / (L * K * Q) * 1e6:.2f} |",
              flush=True)
    print("\nthe stage (sas-pipe segment, fresh subprocess, CPU seconds of all processes and wall):")
    print("| demos | workers | wall (s) | CPU (s) | CPU s / demo | peak RSS: driver | peak RSS: "
          "largest worker |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    print(f"(each table cut to its first {length} steps)" if length else "(whole tables)")
    for n in (20, 100):
        src = out / f"run{n}" / "features"
        if not src.is_dir():
            src.mkdir(parents=True)
            for i in range(n):
                df = pl.read_parquet(paths[i % len(paths)])
                m = pl.read_parquet_metadata(paths[i % len(paths)])
                df = df.head(length) if length else df
                df.with_columns(pl.lit(f"demo-{i:06d}").alias("demo_id")).write_parquet(
                    src / f"demo-{i:06d}.parquet", metadata=m)
        for w in (1, 2):
            shutil.rmtree(out / f"run{n}" / "segmentation", ignore_errors=True)
            t0, c0 = time.time(), _children_cpu()
            driver, worker = _run_watched([sys.executable, "-m", "sas_pipe.cli", "segment",
                                           str(out / f"run{n}"), "--workers", str(w),
                                           "--motor", motor])
            dt, cpu = time.time() - t0, _children_cpu() - c0
            print(f"| {n} | {w} | {dt:.1f} | {cpu:.1f} | {cpu / n:.2f} | {driver / 1024:.0f} MiB "
                  f"| {worker / 1024:.0f} MiB |", flush=True)


def _peak_kib(pid: int) -> int:
    """The process' peak resident set (VmHWM, KiB), 0 once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def _descendants(pid: int) -> list[int]:
    """Every live process below `pid` (from /proc's parent links)."""
    parent: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                parent[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        todo += kids
    return out


def _run_watched(cmd: list[str]) -> tuple[int, int]:
    """Run cmd to its end (an error if it fails), sampling every 0.2 s the peak resident set of
    its process and of each process below it (the engine's workers): (driver KiB, largest
    worker KiB). A worker that starts and ends between two samples is missed, and so is what a
    process adds in its last 0.2 s (the driver's merge, at the end, can fall there)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    driver = worker = 0
    while proc.poll() is None:
        driver = max(driver, _peak_kib(proc.pid))
        worker = max([worker] + [_peak_kib(c) for c in _descendants(proc.pid)])
        time.sleep(0.2)
    if proc.returncode:
        raise SystemExit(f"error: {' '.join(cmd)} failed: {proc.stderr.read().decode()[-500:]}")
    return driver, worker


def _children_cpu() -> float:
    """CPU seconds of finished child processes (and their pool workers, which they wait for)."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--tolerance", type=int, default=5)
    ap.add_argument("--cost", action="store_true")
    ap.add_argument("--recorded-selection", type=Path, default=None, metavar="RECORDED_RUN",
                    help="compare RUN/selection (made with --segments auto) with this run's")
    ap.add_argument("--out", type=Path, default=Path("/tmp/segment-cost"))
    ap.add_argument("--scaling-only", action="store_true", help="--cost: skip the one-demo table")
    ap.add_argument("--length", type=int, default=None, help="--cost: cut the scaling runs' "
                    "tables to this many steps")
    ap.add_argument("--motor", default="policy", help="--cost: the scaling runs' --motor")
    args = ap.parse_args()
    if args.cost:
        cost(args.run, args.out, args.scaling_only, args.length, args.motor)
    elif args.recorded_selection is not None:
        compare_selection(args.run, args.recorded_selection)
    else:
        score(args.run, args.tolerance)


if __name__ == "__main__":
    main()

"""Score `sas-pipe segment` against the recorded labels, and time it.

    python benchmarks/segment.py RUN [--tolerance 5]     # RUN has features/ and segmentation/
    python benchmarks/segment.py RUN --cost [--out DIR]  # timings (docs/segment.md, "Cost")
    python benchmarks/segment.py RUN --recorded-selection RECORDED_RUN   # select --segments auto
    python benchmarks/segment.py RUN --phases [--phase-level] [--orders K] [--events-out FILE]
    python benchmarks/segment.py known-answer [--seed 0] [--noise 0.02 0.05 0.08]
        [--min-changepoints 200] [--progress both|yes|no] [--methods sas-pipe,pelt]
        [--set FIELD=VALUE ...] [--save TABLE.parquet]      # needs pip install -e '.[bench]'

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

--phases: recall of every change of the recorded `phase` (the demonstrator's controller) within
+-tolerance, per phase change; precision against the recorded boundaries, the phase changes,
and the phase changes with the controller's regime switches (the arm PID entering or leaving
saturation, a base command held at its limit: read from the logged levels,
`arm_saturation_switches`, `base_clamp_switches`), each with its 95 % Wilson interval and the
share of steps near such an event (what random detections would score); then with the base
controllers' own caps (`base_cap_switches`), then with the steps where a command level jumps
(`command_jump_switches`: the law changed in one step, whatever the code names it); `--events-out
FILE` writes every event scored against (demo_id, kind, step); and whether each
demonstration's phases, in order, carry the skill names every phase carries most often.
--phase-level adds the same scores (and, with --orders, counts) against the phase level
(sas_pipe/model/phases.py, built from RUN's own tables as `select --segments phases` builds it):
each phase replaced by the skill it is part of, so a change between two joined phases
(approach.drive -> square -> creep, traverse.clear -> drive) is no longer one to find. An extra
reference beside the raw phases, which the issue's targets are scored against.

known-answer: synthetic demonstrations with planted changepoints (`ka_demo`: the motor levels
piecewise linear in two sensor columns, changes of the mean, of the slope with the level
continuous, or of both with a switch of the sensor group), a library of four spaces with and
without a progress column; sas-pipe's segmenter (the stage, public API) beside ruptures' PELT
with a multivariate linear-regression cost and a BIC penalty (noise from differences), recall
and precision at +-2 and +-5 steps with 95 % Wilson intervals per noise level, progress and
kind, and CPU seconds per demonstration.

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
from itertools import pairwise

import numpy as np
import polars as pl

from sas_pipe.artifacts.features import feature_tables
from sas_pipe.artifacts.segments import load_segments
from sas_pipe.artifacts.selection import load_selection
from sas_pipe.constants import RANGES_METADATA_KEY
from sas_pipe.fitting.demo import phase_level
from sas_pipe.model.phases import PhaseLevel
from sas_pipe.segment import command_jumps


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
        # --motor none is CST's return alone, which needs the return's evidence
        cfg = SegmentConfig(abstractions=libfile, max_particles=K, motor=mode,
                            return_weight=1.0 if mode == "none" else 0.0)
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
                                           "--motor", motor]
                                          + (["--return-weight", "1"] if motor == "none"
                                             else []))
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


# --- the demonstrator's phases and its controller's regime switches ------------------------------

def arm_saturation_switches(df: pl.DataFrame, band: float = 0.04, run: int = 5) -> list[int]:
    """Steps where the arm PID's command enters or leaves saturation, from the logged levels:
    the PID scales its command vector down to `rate` x each joint's velocity limit (rate per
    arm phase, sas_pipe.robot.spangle.demonstrator.ARM_RATE), so while saturated the largest
    |m.arm.<joint>| / limit stays at one of those rates. A saturated stretch: at least `run`
    steps within +-band of one rate (the 2 % command noise is 0.02 of the ratio); its first
    step and the step after its last are switches."""
    from sas_pipe.robot.spangle.constants import ARM_VELOCITY_LIMIT_RAD_S
    from sas_pipe.robot.spangle.demonstrator import ARM_RATE
    from sas_pipe.robot.spangle.robot import ARM_DOF

    cols = ["m.arm.q0", "m.arm.q1", "m.arm.q2", "m.arm.wrist"]
    limits = np.array([ARM_VELOCITY_LIMIT_RAD_S[n] for n in ARM_DOF])
    r = (np.abs(df.select(cols).to_numpy()) / limits).max(axis=1)
    out: list[int] = []
    for rate in sorted(set(ARM_RATE.values())):
        on = np.abs(r - rate) <= band
        edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
        for a, b in zip(edges[::2], edges[1::2]):
            if b - a >= run:
                out += [int(a)] + ([int(b)] if b < len(r) else [])
    return sorted(set(out))


def base_clamp_switches(df: pl.DataFrame, window: int = 5, share: float = 0.4) -> list[int]:
    """Steps where a base command starts or stops being held at the robot's limit (the
    recorder clips the noisy command to +-limit, so a clamped command logs the limit itself
    in about half its steps): per command, 'clamped' while at least `share` of the `window`
    steps around hold |level| = limit; a switch where that changes, at least `window` steps
    after the last one."""
    from sas_pipe.robot.spangle.constants import BASE_SPEED_LIMIT_M_S, BASE_TURN_LIMIT_RAD_S

    out: list[int] = []
    for col, lim in (("m.navigation.speed", BASE_SPEED_LIMIT_M_S),
                     ("m.navigation.turn", BASE_TURN_LIMIT_RAD_S)):
        out += held_switches(np.abs(df[col].to_numpy()) >= lim - 1e-9, window, share)
    return sorted(set(out))


def held_switches(at: np.ndarray, window: int, share: float) -> list[int]:
    """The steps where 'held' (at least `share` of the `window` steps around are `at`)
    starts or stops, each at least `window` steps after the last one kept."""
    state = np.convolve(at.astype(float), np.ones(window) / window, mode="same") >= share
    out, last = [], -window
    for s in np.flatnonzero(np.diff(state.astype(int))) + 1:
        if s - last >= window:
            out.append(int(s))
            last = s
    return out


# the base controllers' own velocity caps (sas_pipe.robot.spangle.demonstrator): the line
# follower's speed cap in the approach (0.3 m/s), the traverse (0.2) and the push (at most 0.15;
# traverse.clear drives at 0.15), and the skid steer's minimum turn rate, both signs
BASE_SPEED_CAPS_M_S = (0.3, 0.2, 0.15)


def base_cap_switches(df: pl.DataFrame, band: float = 0.02, window: int = 9,
                      share: float = 0.5) -> list[int]:
    """Steps where a base command starts or stops being held at one of its controller's own
    caps, below the robot's limits (the line follower's `np.clip` of its speed, the minimum
    turn rate): per command and cap, 'held' while at least `share` of the `window` steps
    around lie within +-band of the cap (2 noise sd); a switch where that changes, at least
    `window` steps after the last one. The same kind of regime switch as the arm PID's
    saturation, the controller's law no longer its linear feedback."""
    from sas_pipe.robot.spangle.demonstrator import MIN_TURN_RAD_S

    out: list[int] = []
    for col, caps in (("m.navigation.speed", BASE_SPEED_CAPS_M_S),
                      ("m.navigation.turn", (MIN_TURN_RAD_S,))):
        x = np.abs(df[col].to_numpy())
        for cap in caps:
            out += held_switches(np.abs(x - cap) <= band, window, share)
    return sorted(set(out))


JUMP_Z = 5.0          # command_jumps' threshold: under white noise |z| > 5 is 6e-7 a test
JUMP_NOISE = 0.01     # its noise floor per level, of the level's declared range (record's 2 %
# command noise of a limit, the segmenter's --motor-noise-scale 1e-4 as a variance)


def command_jump_switches(path: Path, df: pl.DataFrame) -> list[int]:
    """Steps where a logged command level (every m.* column, scaled by its declared range)
    jumps by more than JUMP_Z standard errors (sas_pipe.segment.command_jumps): the law
    changed in one step (a new controller or set-point, or a branch of a piecewise law left
    with a jump, such as the line follower's minimum turn rate), whatever the demonstrator's
    code names it. It reads no segmentation."""
    ranges = json.loads(pl.read_parquet_metadata(path)[RANGES_METADATA_KEY])
    cols = [c for c in df.columns if c.startswith("m.")]
    width = np.array([ranges[c][1] - ranges[c][0] for c in cols])
    levels = df.select(cols).to_numpy() / width
    return command_jumps(levels, JUMP_NOISE, JUMP_Z)


def run_phase_level(run: Path) -> PhaseLevel:
    """The phase level of RUN's own feature tables, built as `select --segments phases` builds
    it (sas_pipe.fitting.demo.phase_level: a phase shorter than MIN_PHASE_STEPS steps in most
    demonstrations joined to its neighbour in its segment)."""
    level = phase_level(feature_tables(run))
    if not level.skills:
        raise SystemExit(f"error: {run}: no table has phase labels: no phase level")
    return level


def as_level(df: pl.DataFrame, level: PhaseLevel | None) -> pl.DataFrame:
    """The table with each `phase` replaced by its skill of the phase level and `phase_index`
    by that skill's index (a joined skill's phases then have no change between them); the
    table itself without a level."""
    if level is None:
        return df
    skill = {p: level.skill_of(p) for p in df["phase"].unique().to_list()}
    return df.with_columns(
        phase=pl.col("phase").replace_strict(skill, return_dtype=pl.String),
        phase_index=pl.col("phase").replace_strict({p: level.index(s) for p, s in skill.items()},
                                                   return_dtype=pl.Int32))


def score_phases(run: Path, tol: int, level: PhaseLevel | None = None,
                 events_out: Path | None = None) -> None:
    """Detections against the recorded `phase` labels and the controller's regime switches,
    per boundary kind; and whether each demonstration's skill sequence is its phase sequence.
    With `level`, the phases are the phase level's skills (`as_level`); the regime switches
    are the same (read from the levels)."""
    seg = load_segments(run)
    per_kind: dict[str, list[int]] = {}
    n_det = m_rec = m_phase = m_all = m_caps = m_jumps = 0
    near_steps = near_caps = near_jumps = all_steps = 0
    rows = []
    for p in feature_tables(run):
        df = pl.read_parquet(p).sort("step")
        if "phase_index" not in df.columns or df["phase_index"].null_count() == df.height:
            raise SystemExit(f"error: {p}: no phase labels (a table featurized before they "
                             "were logged); record and featurize again")
        df = as_level(df, level)
        demo = df["demo_id"][0]
        pidx, sidx = df["phase_index"].to_numpy(), df["segment_index"].to_numpy()
        names = df["phase"].to_list()
        cuts = [int(c) for c in np.flatnonzero(np.diff(pidx)) + 1]
        rec = [c for c in cuts if sidx[c] != sidx[c - 1]]
        switches = arm_saturation_switches(df) + base_clamp_switches(df)
        mine = seg.filter(pl.col("demo_id") == demo).sort("start_step")
        found = mine["start_step"].to_list()[1:]
        err, _ = match(cuts, found, tol)
        for c, e in zip(cuts, err):
            kind = f"{names[c - 1]}->{names[c]}"
            per_kind.setdefault(kind, []).append(e is not None)
        n_det += len(found)
        m_rec += match(rec, found, tol)[1]
        m_phase += match(cuts, found, tol)[1]
        events = sorted(set(cuts) | set(switches))
        m_all += match(events, found, tol)[1]
        near = np.zeros(df.height, dtype=bool)
        for e in events:
            near[max(0, e - tol):e + tol + 1] = True
        near_steps, all_steps = near_steps + int(near.sum()), all_steps + df.height
        wide = sorted(set(events) | set(base_cap_switches(df)))
        m_caps += match(wide, found, tol)[1]
        for e in wide:
            near[max(0, e - tol):e + tol + 1] = True
        near_caps += int(near.sum())
        jumps = command_jump_switches(p, df)
        law = sorted(set(wide) | set(jumps))
        m_jumps += match(law, found, tol)[1]
        for e in law:
            near[max(0, e - tol):e + tol + 1] = True
        near_jumps += int(near.sum())
        rows += [{"demo_id": demo, "kind": k, "step": e} for k, v in (
            ("phase change", cuts), ("arm saturation", arm_saturation_switches(df)),
            ("base clamp", base_clamp_switches(df)), ("base cap", base_cap_switches(df)),
            ("command jump", jumps)) for e in v]
    total = sum(len(v) for v in per_kind.values())
    found_all = sum(sum(v) for v in per_kind.values())
    print(f"phase changes found within +-{tol}: {found_all}/{total} = "
          f"{ka_fmt(found_all, total)} (95 % Wilson interval)")
    print(f"precision, detections matched one-to-one within +-{tol} (of {n_det}):")
    print(f"  against the recorded segment boundaries: {ka_fmt(m_rec, n_det)}")
    print(f"  against every phase change:              {ka_fmt(m_phase, n_det)}")
    print(f"  against the phase changes and the controller's regime switches: "
          f"{ka_fmt(m_all, n_det)} ({m_all}/{n_det})")
    print(f"  (steps within +-{tol} of a phase change or switch: {near_steps / all_steps:.0%} "
          "of all, the share a detection at a random step would score)")
    print(f"  and the base controllers' own caps' switches (speed caps, minimum turn) too: "
          f"{ka_fmt(m_caps, n_det)} ({m_caps}/{n_det}; random: {near_caps / all_steps:.0%})")
    print(f"  and the commands' jumps too (a law changed in one step, |z| > {JUMP_Z:g}): "
          f"{ka_fmt(m_jumps, n_det)} ({m_jumps}/{n_det}; random: {near_jumps / all_steps:.0%})")
    if events_out is not None:
        pl.DataFrame(rows, schema={"demo_id": pl.String, "kind": pl.String, "step": pl.Int64}
                     ).write_parquet(events_out)
    print("\nper phase change (found / demonstrations):")
    print("| phase change | found | of |\n| --- | ---: | ---: |")
    for kind, v in per_kind.items():
        print(f"| {kind} | {sum(v)} | {len(v)} |")
    seqs = phase_skills(run, seg, level)
    ok, modal = sequences_followed(seqs)
    distinct = len(set(modal.values())) == len(modal)
    print(f"\nphase -> its modal skill: {dict(sorted(modal.items()))}")
    print(f"demonstrations whose every phase's most-covering skill is that phase's modal skill: "
          f"{ok}/{len(seqs)}; modal skills distinct across phases: {distinct} "
          f"({len(set(modal.values()))} names for {len(modal)} phases)")


def phase_skills(run: Path, seg: pl.DataFrame, level: PhaseLevel | None = None
                 ) -> dict[str, list[tuple[str, str]]]:
    """Per demonstration, its phases in order (re-entries kept), each with the skill most of
    its steps carry; with `level`, the phase level's skills in place of the phases."""
    seqs = {}
    for p in feature_tables(run):
        df = as_level(pl.read_parquet(p, columns=["demo_id", "step", "phase", "phase_index"]),
                      level).sort("step")
        demo, names = df["demo_id"][0], df["phase"].to_list()
        cuts = np.flatnonzero(np.diff(df["phase_index"].to_numpy())) + 1
        mine = seg.filter(pl.col("demo_id") == demo).sort("start_step")
        k = np.searchsorted(mine["start_step"].to_numpy(), df["step"].to_numpy(),
                            side="right") - 1
        skill = mine["skill"].to_numpy()[k]
        runs = np.concatenate([[0], cuts, [df.height]])
        seqs[demo] = [(names[a], Counter(skill[a:b]).most_common(1)[0][0])
                      for a, b in pairwise(runs)]
    return seqs


def sequences_followed(seqs: dict[str, list[tuple[str, str]]]) -> tuple[int, dict[str, str]]:
    """How many demonstrations give every phase its modal skill, and the modal skills."""
    modal = {}
    for ph in {n for s in seqs.values() for n, _ in s}:
        modal[ph] = Counter(sk for s in seqs.values() for n, sk in s if n == ph).most_common(
            1)[0][0]
    return sum(all(sk == modal[n] for n, sk in s) for s in seqs.values()), modal


def fold_orders(run: Path, k: int, level: PhaseLevel | None = None) -> None:
    """The phase-sequence count when the reduce folds the demonstrations in other orders: k
    rotations of the file order and its reverse. Each order is a scratch run whose feature
    tables link RUN's under names sorting in that order, with RUN's per-demonstration files
    copied under the same names (reused: same settings and table digest), so only the merge
    runs again, with RUN's settings (its manifest)."""
    import tempfile

    from sas_pipe.segment import SegmentConfig, segment

    conf = json.loads((run / "manifest.json").read_text())["stages"]["segment"]["config"]
    conf = {f: v for f, v in conf.items() if f != "features_dir"}
    if conf.get("abstractions"):
        conf["abstractions"] = Path(conf["abstractions"])
    cfg = SegmentConfig(**conf)
    paths = feature_tables(run)
    n = len(paths)
    orders = [(f"rotated by {r}", paths[r:] + paths[:r])
              for r in sorted({round(i * n / k) for i in range(k)})]
    orders.append(("reversed", paths[::-1]))
    print("\nphase sequences followed, the reduce folding the demonstrations in other orders "
          "(RUN's settings; file order first):")
    counts: list[int] = []
    counts_level: list[int] = []
    for label, order in orders:
        with tempfile.TemporaryDirectory() as tmp:
            scratch = Path(tmp)
            (scratch / "features").mkdir()
            demos = scratch / "segmentation" / "demos"
            demos.mkdir(parents=True)
            shutil.copy(run / "manifest.json", scratch / "manifest.json")
            for i, p in enumerate(order):
                name = f"{i:04d}-{p.name}"
                (scratch / "features" / name).symlink_to(p.resolve())
                mine = run / "segmentation" / "demos" / p.name
                if mine.is_file():
                    shutil.copy(mine, demos / name)
            seg = segment(scratch, cfg).segments
            ok, _ = sequences_followed(phase_skills(scratch, seg))
            if level is not None:
                ok_level, _ = sequences_followed(phase_skills(scratch, seg, level))
        counts.append(ok)
        print(f"  {label}: {ok}/{n}" + ("" if level is None else
                                          f" (phase level: {ok_level}/{n})"))
        if level is not None:
            counts_level.append(ok_level)
    print(f"  median {float(np.median(counts)):g}, fewest {min(counts)}, most {max(counts)} "
          f"of {n}")
    if level is not None:
        print(f"  phase level: median {float(np.median(counts_level)):g}, fewest "
              f"{min(counts_level)}, most {max(counts_level)} of {n}")


# --- known answers: synthetic demonstrations with planted changepoints ---------------------------

KA_KINDS = ("mean", "slope", "both")
KA_GROUPS = (("s.g1.x", "s.g1.y"), ("s.g2.x", "s.g2.y"))
KA_PROGRESS = "s.prog.p"
KA_MOTOR = ("m.arm.u0", "m.arm.u1")
KA_SPACES = {"G1": ["s.g1.*"], "G2": ["s.g2.*"], "X": ["s.g1.x", "s.g2.x"],
             "Y": ["s.g1.y", "s.g2.y"]}
KA_INSTALL = ("the known-answer peer needs ruptures, a benchmark dependency: "
              "pip install -e '.[bench]' (or pip install ruptures)")


def ka_demo(seed: tuple[int, ...], kind: str, noise: float) -> tuple[pl.DataFrame, list[int]]:
    """One synthetic demonstration and its changepoints (the first step of every segment after
    the first).

    4-6 segments of 60-200 steps. Four sensor columns in two groups (g1, g2), each a path in
    [0.05, 0.95] that never stops: 0.004-0.01 a step, turning at random (once in 80 steps)
    and at the bounds, so that a change of slope shows within a few steps; a progress column
    t / (T - 1). The two motor levels are, in segment k, c_k + W_k (x_g - 0.5) + noise, linear
    in the two columns of the segment's group g. At a changepoint of kind
    - mean: c jumps by 0.1-0.3 per level (either sign), W and the group stay;
    - slope: W changes by 0.5-1.5 per entry (either sign), c moves so that the level is
      continuous at the changepoint, the group stays;
    - both: the other group, with new W and c (a jump of the level and of its law).
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    lengths = rng.integers(60, 201, size=int(rng.integers(4, 7)))
    T = int(lengths.sum())
    t = np.arange(T, dtype=np.float64)
    sensors = {}
    for col in (c for g in KA_GROUPS for c in g):
        x = np.empty(T)
        x[0], v = rng.uniform(0.2, 0.8), rng.uniform(0.004, 0.01) * rng.choice([-1.0, 1.0])
        for i in range(1, T):   # a sensor that keeps moving: turns at random and at the bounds
            if rng.random() < 1 / 80 or not 0.05 < x[i - 1] + v < 0.95:
                v = -np.sign(v) * rng.uniform(0.004, 0.01)
            x[i] = x[i - 1] + v
        sensors[col] = x
    g = int(rng.integers(2))
    W = rng.uniform(0.5, 1.5, (2, 2)) * rng.choice([-1.0, 1.0], (2, 2))
    c = rng.uniform(-0.3, 0.3, 2)
    m = np.empty((T, 2))
    cuts = np.concatenate([[0], np.cumsum(lengths)])
    for k in range(len(lengths)):
        a, b = int(cuts[k]), int(cuts[k + 1])
        if k:
            x_at = np.array([sensors[col][a] for col in KA_GROUPS[g]]) - 0.5
            if kind == "mean":
                step = rng.uniform(0.1, 0.3, 2) * rng.choice([-1.0, 1.0], 2)
                c = np.where(np.abs(c + step) > 0.5, c - step, c + step)
            elif kind == "slope":
                dW = rng.uniform(0.5, 1.5, (2, 2)) * rng.choice([-1.0, 1.0], (2, 2))
                new = np.where(np.abs(W + dW) > 2.0, W - dW, W + dW)
                c, W = c + (W - new) @ x_at, new    # the level is continuous at a
            else:
                g = 1 - g
                W = rng.uniform(0.5, 1.5, (2, 2)) * rng.choice([-1.0, 1.0], (2, 2))
                c = rng.uniform(-0.3, 0.3, 2)
        X = np.column_stack([sensors[col][a:b] for col in KA_GROUPS[g]]) - 0.5
        m[a:b] = c + X @ W.T
    m += noise * rng.standard_normal((T, 2))
    cols = {"demo_id": [f"ka-{'-'.join(map(str, seed))}"] * T,
            "step": np.arange(T, dtype=np.int64), "t": t * 0.05, **sensors,
            KA_PROGRESS: t / (T - 1)}
    for j, name in enumerate(KA_MOTOR):
        cols[name] = m[:, j]
        cols["a." + name[2:]] = np.append(np.diff(m[:, j]), 0.0)
    return pl.DataFrame(cols), [int(v) for v in cuts[1:-1]]


def ka_ranges(progress: bool) -> dict[str, list[float]]:
    out = {c: [0.0, 1.0] for g in KA_GROUPS for c in g}
    out[KA_PROGRESS] = [0.0, 1.0]
    for name in KA_MOTOR:
        out[name] = [-1.0, 1.0]
        out["a." + name[2:]] = [-2.0, 2.0]
    return out


def ka_library(progress: bool) -> str:
    """The four spaces, each with the progress column when `progress`."""
    extra = [KA_PROGRESS] if progress else []
    return "".join(f'[[abstraction]]\nname = "{n}"\nsensors = {json.dumps(s + extra)}\n'
                   f'motor = "arm"\n\n' for n, s in KA_SPACES.items())


class KALinearCost:
    """ruptures cost: the residual sum of squares of the motor levels' least-squares regression
    on [sensor columns, 1] over the segment, from prefix sums (one small solve a call)."""

    model = "multivariate-linear"

    def __init__(self, min_size: int):
        self.min_size = min_size

    def fit(self, signal: np.ndarray):
        """signal: (T, C + P): the C motor levels, then the P covariates (constant included)."""
        self.signal = signal
        Y, X = signal[:, :len(KA_MOTOR)], signal[:, len(KA_MOTOR):]
        z = np.zeros
        self.XX = np.concatenate([z((1,) + (X.shape[1],) * 2),
                                  np.cumsum(X[:, :, None] * X[:, None, :], axis=0)])
        self.XY = np.concatenate([z((1, X.shape[1], Y.shape[1])),
                                  np.cumsum(X[:, :, None] * Y[:, None, :], axis=0)])
        self.YY = np.concatenate([[0.0], np.cumsum((Y * Y).sum(axis=1))])
        return self

    def error(self, start: int, end: int) -> float:
        A = self.XX[end] - self.XX[start]
        B = self.XY[end] - self.XY[start]
        # a tiny ridge keeps a short segment's solve defined (PELT's min_size keeps it >= P)
        coef = np.linalg.solve(A + 1e-9 * np.eye(len(A)), B)
        return float(self.YY[end] - self.YY[start] - (B * coef).sum())


def ka_noise_variance(Y: np.ndarray) -> float:
    """The motor levels' noise variance from their first differences (robust: the MAD), pooled
    over the columns: no oracle."""
    d = np.diff(Y, axis=0)
    mad = np.median(np.abs(d - np.median(d, axis=0)), axis=0)
    return float(np.mean((1.4826 * mad) ** 2 / 2.0))


def ka_pelt(df: pl.DataFrame, covariates: list[str], min_size: int) -> list[int]:
    """ruptures' PELT with the multivariate linear-regression cost and a BIC penalty:
    sigma^2 (number of coefficients) log T, sigma^2 estimated from differences."""
    import ruptures as rpt

    class Cost(KALinearCost, rpt.base.BaseCost):
        pass

    Y = df.select(KA_MOTOR).to_numpy()
    X = np.column_stack([df.select(covariates).to_numpy(), np.ones(df.height)])
    pen = ka_noise_variance(Y) * Y.shape[1] * X.shape[1] * np.log(df.height)
    algo = rpt.Pelt(custom_cost=Cost(min_size), min_size=min_size, jump=1)
    return algo.fit(np.column_stack([Y, X])).predict(pen=pen)[:-1]


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of k successes in n (95 % by default)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    mid = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(max(0.0, mid - half)), float(min(1.0, mid + half))


def ka_cells(seed: int, noises: list[float], min_cps: int):
    """Per (noise, kind): the demonstrations, generated until they hold >= min_cps changepoints."""
    for i, noise in enumerate(noises):
        for j, kind in enumerate(KA_KINDS):
            demos, n = [], 0
            while n < min_cps:
                df, cps = ka_demo((seed, i, j, len(demos)), kind, noise)
                demos.append((df, cps))
                n += len(cps)
            yield noise, kind, demos


def ka_fmt(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{k / max(n, 1):.0%} [{lo:.0%}, {hi:.0%}]"


def known_answer(out: Path, seed: int, noises: list[float], min_cps: int,
                 progress: list[bool], methods: list[str], settings: dict,
                 workers: int) -> pl.DataFrame:
    """Run both segmenters on every cell; print and return the table (one row per cell and
    method): changepoints, detections, matches at +-2 and +-5, CPU seconds."""
    from sas_pipe.engine import EngineConfig
    from sas_pipe.segment import SegmentConfig, segment

    if "pelt" in methods:
        try:
            import ruptures  # noqa: F401
        except ImportError:
            raise SystemExit(f"error: {KA_INSTALL}") from None
    rows = []
    for noise, kind, demos in ka_cells(seed, noises, min_cps):
        for prog in progress:
            covs = [c for g in KA_GROUPS for c in g] + ([KA_PROGRESS] if prog else [])
            found: dict[str, list[list[int]]] = {}
            cpu: dict[str, float] = {}
            if "sas-pipe" in methods:
                run = out / f"n{noise:g}-{kind}-{'prog' if prog else 'noprog'}"
                shutil.rmtree(run, ignore_errors=True)
                (run / "features").mkdir(parents=True)
                meta = {RANGES_METADATA_KEY: json.dumps(ka_ranges(prog))}
                for df, _ in demos:
                    df.write_parquet(run / "features" / f"{df['demo_id'][0]}.parquet",
                                     metadata=meta)
                lib = run / "library.toml"
                lib.write_text(ka_library(prog))
                cfg = SegmentConfig(abstractions=lib, **settings)
                t0 = time.process_time()
                segment(run, cfg, EngineConfig(workers=workers, progress=False))
                cpu["sas-pipe"] = time.process_time() - t0
                seg = load_segments(run)
                found["sas-pipe"] = [seg.filter(pl.col("demo_id") == df["demo_id"][0])
                                     .sort("start_step")["start_step"].to_list()[1:]
                                     for df, _ in demos]
            if "pelt" in methods:
                t0 = time.process_time()
                found["pelt"] = [ka_pelt(df, covs, settings.get("min_segment_steps", 10))
                                 for df, _ in demos]
                cpu["pelt"] = time.process_time() - t0
            for method, per_demo in found.items():
                row = {"noise": noise, "progress": prog, "kind": kind, "method": method,
                       "demos": len(demos), "changepoints": sum(len(c) for _, c in demos),
                       "detections": sum(len(f) for f in per_demo),
                       "cpu_s": cpu[method]}
                for tol in (2, 5):
                    hit = used = 0
                    for (_, truth), f in zip(demos, per_demo):
                        err, u = match(truth, f, tol)
                        hit += sum(e is not None for e in err)
                        used += u
                    row[f"found_{tol}"], row[f"matched_{tol}"] = hit, used
                rows.append(row)
                print(ka_line(row), flush=True)
    return pl.DataFrame(rows)


KA_HEADER = ("| noise | progress | kind | method | changepoints | recall +-2 | precision +-2 | "
             "recall +-5 | precision +-5 | CPU s / demo |\n"
             "| ---: | --- | --- | --- | ---: | --- | --- | --- | --- | ---: |")


def ka_line(r: dict) -> str:
    return (f"| {r['noise']:g} | {'yes' if r['progress'] else 'no'} | {r['kind']} | "
            f"{r['method']} | {r['changepoints']} | {ka_fmt(r['found_2'], r['changepoints'])} | "
            f"{ka_fmt(r['matched_2'], r['detections'])} | "
            f"{ka_fmt(r['found_5'], r['changepoints'])} | "
            f"{ka_fmt(r['matched_5'], r['detections'])} | {r['cpu_s'] / r['demos']:.2f} |")


def ka_summary(table: pl.DataFrame) -> None:
    """Pooled over the kinds: one line per noise level, progress and method."""
    print("\npooled over the three kinds:")
    print(KA_HEADER.replace("| kind ", "").replace("| --- | --- | --- | ---: |",
                                                   "| --- | --- | ---: |", 1))
    agg = table.group_by("noise", "progress", "method", maintain_order=True).agg(
        pl.col("demos", "changepoints", "detections", "cpu_s", "found_2", "matched_2",
               "found_5", "matched_5").sum())
    for r in agg.iter_rows(named=True):
        print(ka_line({**r, "kind": "-"}).replace("| - ", "", 1))


def known_answer_main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(
        prog="segment.py known-answer",
        description="sas-pipe's segmenter against ruptures' PELT on synthetic demonstrations "
        "with planted changepoints (ka_demo's docstring gives the data).")
    ap.add_argument("--out", type=Path, default=Path("/tmp/segment-known-answer"))
    ap.add_argument("--seed", type=int, default=0, help="the demonstrations' seed set")
    ap.add_argument("--noise", type=float, nargs="+", default=[0.02, 0.05, 0.08])
    ap.add_argument("--min-changepoints", type=int, default=200, help="per noise and kind")
    ap.add_argument("--progress", choices=("both", "yes", "no"), default="both",
                    help="spaces with the progress column, without, or both")
    ap.add_argument("--methods", default="sas-pipe,pelt")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a SegmentConfig field for sas-pipe (repeatable), e.g. --set "
                    "motor_basis=linear")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--save", type=Path, default=None, help="write the table as Parquet")
    args = ap.parse_args(argv)
    settings = {}
    for kv in args.set:
        k, _, v = kv.partition("=")
        settings[k] = json.loads(v) if v[:1] in "-0123456789[{tn" and v not in ("none",) else v
    progress = {"both": [True, False], "yes": [True], "no": [False]}[args.progress]
    print(KA_HEADER)
    table = known_answer(args.out, args.seed, args.noise, args.min_changepoints, progress,
                         args.methods.split(","), settings, args.workers)
    ka_summary(table)
    if args.save:
        table.write_parquet(args.save)


def main() -> None:
    if sys.argv[1:2] == ["known-answer"]:
        return known_answer_main(sys.argv[2:])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--tolerance", type=int, default=5)
    ap.add_argument("--cost", action="store_true")
    ap.add_argument("--phases", action="store_true", help="score against the recorded phase "
                    "labels and the controller's regime switches")
    ap.add_argument("--recorded-selection", type=Path, default=None, metavar="RECORDED_RUN",
                    help="compare RUN/selection (made with --segments auto) with this run's")
    ap.add_argument("--out", type=Path, default=Path("/tmp/segment-cost"))
    ap.add_argument("--scaling-only", action="store_true", help="--cost: skip the one-demo table")
    ap.add_argument("--length", type=int, default=None, help="--cost: cut the scaling runs' "
                    "tables to this many steps")
    ap.add_argument("--motor", default="policy", help="--cost: the scaling runs' --motor")
    ap.add_argument("--orders", type=int, default=0, metavar="K", help="--phases: also the "
                    "phase-sequence count with the demonstrations folded in K rotations of "
                    "the file order and the reverse (only the merge reruns)")
    ap.add_argument("--phase-level", action="store_true", help="--phases: after the scores "
                    "against the raw phases, the same scores against the phase level's skills "
                    "(short phases joined as `select --segments phases` joins them)")
    ap.add_argument("--events-out", type=Path, default=None, metavar="FILE", help="--phases: "
                    "write every demonstration's phase changes and switches (demo_id, kind, "
                    "step) to this parquet file (studies/segment_unmatched reads it)")
    args = ap.parse_args()
    if args.events_out is not None and not args.phases:
        ap.error("--events-out goes with --phases")
    if args.phase_level and not args.phases:
        ap.error("--phase-level goes with --phases")
    if args.cost:
        cost(args.run, args.out, args.scaling_only, args.length, args.motor)
    elif args.phases:
        score_phases(args.run, args.tolerance, events_out=args.events_out)
        level = run_phase_level(args.run) if args.phase_level else None
        if level is not None:
            print(f"\n--- against the phase level ({len(level.skills)} skills: phases shorter "
                  f"than {level.min_steps} steps in most demonstrations joined to a neighbour; "
                  "an extra reference, not the demonstrator's phase changes) ---")
            print("skills: " + ", ".join(level.names))
            score_phases(args.run, args.tolerance, level)
        if args.orders:
            fold_orders(args.run, args.orders, level)
    elif args.recorded_selection is not None:
        for run in (args.run, args.recorded_selection):   # one line, as the stages say it
            if not (run / "selection" / "selection.parquet").is_file():
                sys.exit(f"error: {run}: no selection/selection.parquet; run `sas-pipe select "
                         f"{run}` first")
        compare_selection(args.run, args.recorded_selection)
    else:
        score(args.run, args.tolerance)


if __name__ == "__main__":
    main()

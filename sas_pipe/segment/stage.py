"""segment(run_dir, cfg, engine): find the skill segments, as a map-reduce over demonstrations.

map (demo_task, one per feature table): the MAP segmentation of the demonstration
(viterbi.py) and each segment's merge statistics, written atomically to
RUN/segmentation/demos/<table>.parquet; a table whose file exists with the same settings is
skipped (resume). reduce: the chains, read back in file order, folded into one chain of
skills in several orders and named by the folds' consensus (merge.py), then
RUN/segmentation/segments.parquet (DESIGN.md "segment") written atomically. A table that
fails does not stop the others (the batch policy, sas_pipe.batch): it is named in one line,
segments.parquet is written over the others and the stage exits 4; `select --segments auto`
then leaves that table out in a line of its own (it has no detected segments). A per-table file is reused only when its settings and its table's
content digest match.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.artifacts.features import (
    feature_tables,
    left_out,
)
from sas_pipe.artifacts.run_robot import with_robot_library
from sas_pipe.batch import Batch
from sas_pipe.constants import FEATURES_DIR
from sas_pipe.digests import file_digest
from sas_pipe.engine import EngineConfig, iter_tasks
from sas_pipe.errors import InputFileError, RunDirError
from sas_pipe.fsutil import atomic_output, ensure_writable_dir, remove_stale_temps, update_manifest
from sas_pipe.programs.library import load_library
from sas_pipe.runlock import locks_run
from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.consolidate import activity, drop_settling, drop_smooth, merge_adjacent
from sas_pipe.segment.merge import (
    JUMP_WINDOW,
    ChainMerger,
    LevelStats,
    SegmentStats,
    align_boundaries,
    consensus,
    cut_jumps,
    fold_starts,
    join_continuous,
    join_limit,
    join_occasional,
    join_recurrent,
)
from sas_pipe.segment.tables import DemoData, SegmentPlan, build_plan, load_demo, returns
from sas_pipe.segment.viterbi import FoundSegment, segment_demo

SEGMENTATION_DIR = "segmentation"
DEMOS_SUBDIR = "demos"
SEGMENTS_FILE = "segments.parquet"
SETTINGS_KEY = "sas_pipe.segment_settings"
DEMO_FILE_VERSION = 5   # 2: each segment's command-level statistics (levels_s, levels_ss);
#                         3-4: the command's jump at each segment's start (cut_z), the
#                         program the merge compares (program), its activity (active_rms);
#                         5: the mean levels of its first and last steps (levels_in, _out)
TABLE_DIGEST_KEY = "sas_pipe.segment_table_digest"   # SHA-256 of the feature table segmented
SEGMENTS_SCHEMA = {"demo_id": pl.String, "segment_index": pl.Int32, "start_step": pl.Int64,
                   "end_step": pl.Int64, "skill": pl.String, "abstraction": pl.String,
                   "log_evidence": pl.Float64}


@dataclass(frozen=True)
class DemoItem:
    path: Path
    out: Path
    plan: SegmentPlan
    cfg: SegmentConfig
    settings: str


@dataclass
class SegmentResult:
    out_path: Path
    segments: pl.DataFrame
    n_demos: int
    skipped: int
    # abstractions left out of every table, and why (a program some logs could not feed)
    left_out_abstractions: dict[str, str] = field(default_factory=dict)


def settings_fingerprint(cfg: SegmentConfig) -> str:
    """What a per-demonstration file depends on (not the merge threshold or the paths)."""
    d = cfg.to_dict()
    for k in ("features_dir", "merge_min_log_bf", "merge_on", "merge_join_z",
              "merge_occasional_share", "merge_align_margin", "merge_join_by",
              "merge_recurrent_sd"):
        d.pop(k)
    if d["same_program_penalty"] == 0:  # the model without it: files made before it stay valid
        d.pop("same_program_penalty")
    if d["driver_penalty"] == 0:        # the same for the driving-program penalty
        for k in ("driver_penalty", "driver_unit", "driver_idle"):
            d.pop(k)
        if d["settle_z"] == 0:          # the settling rule's activity threshold
            d.pop("driver_active_frac")
    elif d["driver_idle"] == "set":     # runs made before the field stay valid
        d.pop("driver_idle")
    if d["first_level"] == "recorded":  # the model before the field: its files stay valid
        d.pop("first_level")
    if d["smooth_f"] == 0:
        d.pop("smooth_f")
    d["abstractions"] = Path(cfg.abstractions).read_text() if cfg.abstractions else "default"
    d["demo_file"] = DEMO_FILE_VERSION
    return json.dumps(d, sort_keys=True)


def demo_task(item: DemoItem) -> int:
    """Map: segment one table and write its chain; returns the number of segments."""
    digest = file_digest(item.path)
    if _complete(item.out, item.settings, digest):
        return -1
    d = load_demo(item.path, item.plan, item.cfg)
    R = returns(d.reward)
    try:
        found = search(d, R, item.cfg)
        found = merge_adjacent(d, R, found, item.cfg.changepoints, item.cfg.consolidate,
                               item.cfg.consolidate_min_log_bf)
        found = drop_settling(d, R, found, item.cfg.changepoints, item.cfg.settle_z,
                              item.cfg.driver_active_frac,
                              float(np.sqrt(item.cfg.motor_noise_scale)))
        found = drop_smooth(d, R, found, item.cfg.changepoints, item.cfg.smooth_f,
                            float(np.sqrt(item.cfg.motor_noise_scale)))
    except ValueError as exc:
        raise InputFileError(item.path, str(exc)) from None
    programs = list(dict.fromkeys(m.motor for m in item.plan.models))
    merge_program = d.merge_program(programs)
    rows = []
    jumps = cut_jumps(d.motor, [s.start for s in found], [s.end for s in found],
                      float(np.sqrt(item.cfg.motor_noise_scale)))
    for i, s in enumerate(found):
        m = item.plan.models[s.model]
        Phi = d.features[s.model, s.start:s.end + 1, :m.basis.n_basis]
        # The skill's own return: -1 a step to the segment's end, where its subgoal is reached.
        y = item.cfg.goal_reward - (s.end - np.arange(s.start, s.end + 1)).astype(np.float64)
        st = SegmentStats.of(Phi, y)
        lv = LevelStats.of(d.motor[s.start:s.end + 1])
        w = min(JUMP_WINDOW, s.end - s.start + 1)
        rows.append({"demo_id": d.demo_id, "segment_index": i,
                     "start_step": int(d.steps[s.start]), "end_step": int(d.steps[s.end]),
                     "abstraction": m.name, "log_evidence": s.log_evidence,
                     "stats_A": st.A.ravel().tolist(), "stats_b": st.b.tolist(),
                     "stats_yy": st.yy, "stats_n": st.n,
                     "levels_s": lv.s.tolist(), "levels_ss": lv.ss.tolist(),
                     "cut_z": jumps[i],
                     "levels_in": d.motor[s.start:s.start + w].mean(axis=0).tolist(),
                     "levels_out": d.motor[s.end + 1 - w:s.end + 1].mean(axis=0).tolist(),
                     "program": merge_program[driving_program(d, s.start, s.end)],
                     "active_rms": activity(d, s.start, s.end)})
    df = pl.DataFrame(rows, schema_overrides={"segment_index": pl.Int32})
    with atomic_output(item.out) as tmp:
        df.write_parquet(tmp, metadata={SETTINGS_KEY: item.settings,
                                        TABLE_DIGEST_KEY: digest})
    return len(rows)


def driving_program(d: DemoData, start: int, end: int) -> int:
    """The program that drives most in steps start..end: the largest RMS of one of its levels
    (over max(|lo|, |hi|) of the level's range), read from the commands, not the model."""
    assert d.levels is not None and d.program_columns is not None
    x = d.levels[start:end + 1]
    rms = np.sqrt((x * x).mean(axis=0))
    return int(np.argmax([rms[c].max() if len(c) else 0.0 for c in d.program_columns]))


def search(d: DemoData, R: np.ndarray, cfg: SegmentConfig) -> list[FoundSegment]:
    """The MAP segmentation of one loaded demonstration with cfg's changepoint prior."""
    if cfg.driver_penalty:   # the driving-set prior, from the command levels
        return segment_demo(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own,
                            levels=d.levels, groups=d.driver_groups(cfg.driver_unit),
                            motor_design=d.motor_design)
    return segment_demo(R, d.features, d.precisions, cfg.changepoints, d.motor, d.own,
                        d.program, motor_design=d.motor_design)


def _complete(path: Path, settings: str, table_digest: str) -> bool:
    if not path.is_file():
        return False
    try:
        meta = pl.read_parquet_metadata(path)
        return meta.get(SETTINGS_KEY) == settings and meta.get(TABLE_DIGEST_KEY) == table_digest
    except (OSError, ValueError, pl.exceptions.PolarsError):
        return False


@locks_run("segment")
def segment(run_dir: str | Path, cfg: SegmentConfig | None = None,
            engine: EngineConfig | None = None) -> SegmentResult:
    """Find every demonstration's skill segments and name them across demonstrations."""
    cfg = cfg or SegmentConfig()
    engine = engine or EngineConfig()
    run_dir = Path(run_dir)
    cfg = with_robot_library(cfg, run_dir)   # another robot's run: its library by default
    if not run_dir.is_dir():
        raise RunDirError(run_dir, "no such run directory", "run `sas-pipe featurize` first")
    paths = feature_tables(run_dir, cfg.features_dir or run_dir / FEATURES_DIR)
    # the abstractions whose programs featurize left out of some tables: out of every table
    gone = left_out(paths, load_library(cfg.abstractions))
    dropped = gone.abstractions
    plan = build_plan(paths[0], cfg, list(dropped), gone.columns)
    out_dir = ensure_writable_dir(run_dir / SEGMENTATION_DIR)
    demo_dir = ensure_writable_dir(out_dir / DEMOS_SUBDIR)
    remove_stale_temps(out_dir)
    remove_stale_temps(demo_dir)
    settings = settings_fingerprint(cfg)
    items = [DemoItem(p, demo_dir / p.name, plan, cfg, settings) for p in paths]
    batch = Batch("segment")
    skipped = 0
    done: list[int] = []
    for i, outcome in iter_tasks(demo_task, items, engine, "segment"):
        n = batch.result(paths[i].name, outcome)
        if n is not None:
            done.append(i)
            skipped += n == -1
    if not done:
        raise batch.error()
    good = [items[i].out for i in sorted(done)]   # file order, whatever order they finished in
    segments = merge_chains(good, plan, cfg)
    out_path = out_dir / SEGMENTS_FILE
    with atomic_output(out_path) as tmp:
        segments.write_parquet(tmp)
    update_manifest(run_dir, "segment", {"config": cfg.to_dict(), "n_demos": len(good),
                                         "n_skills": segments["skill"].n_unique(),
                                         "failed": dict(batch.failures)})
    return batch.finish(SegmentResult(out_path, segments, len(good), skipped, dropped))


def merge_chains(files: list[Path], plan: SegmentPlan, cfg: SegmentConfig) -> pl.DataFrame:
    """The reduce: fold the demonstrations' chains into a template in several orders (each a
    rotation of the file order, merge.fold_starts), each fold's skills joined where the command
    is continuous; the skills are the consensus of the folds (merge.consensus)."""
    n_basis = {m.name: m.basis.n_basis for m in plan.models}
    loaded = []
    for f in files:
        df = pl.read_parquet(f)
        chain, levels = [], []
        for r in df.iter_rows(named=True):
            n = n_basis[r["abstraction"]]
            chain.append((r["abstraction"], SegmentStats(
                np.asarray(r["stats_A"]).reshape(n, n), np.asarray(r["stats_b"]),
                r["stats_yy"], r["stats_n"])))
            levels.append(LevelStats(np.asarray(r["levels_s"], dtype=np.float64),
                                     np.asarray(r["levels_ss"], dtype=np.float64),
                                     r["stats_n"]))
        # a segment in which nothing drives has no program to tell ("": it may join any)
        programs = [p if rms >= cfg.driver_active_frac else "" for p, rms in
                    zip(df["program"].to_list(), df["active_rms"].to_list())]
        loaded.append((df.drop(["stats_A", "stats_b", "stats_yy", "stats_n", "levels_s",
                                "levels_ss", "program", "active_rms"]),
                       chain, programs, levels))
    if not loaded:
        return pl.DataFrame(schema=SEGMENTS_SCHEMA)
    lengths = [[st.n for _, st in c] for _, c, _, _ in loaded]
    labels = []
    for first in fold_starts(len(loaded)):
        merger = ChainMerger(cfg.return_prior, cfg.merge_min_log_bf, cfg.merge_on,
                             levels_prior=cfg.motor_prior)
        ids: dict[int, list[int]] = {}
        for k in [*range(first, len(loaded)), *range(first)]:
            _, chain, programs, levels = loaded[k]
            ids[k] = merger.add(chain, programs, levels)
        # skills the demonstrations pass between with a continuous command: one controller
        joined = join_continuous([(ids[k], loaded[k][0]["cut_z"].to_list())
                                  for k in range(len(loaded))], cfg.merge_join_z,
                                 lengths if cfg.merge_join_by == "length" else None)
        labels.append([joined[sid] for k in range(len(loaded)) for sid in ids[k]])
    positions = np.concatenate([np.arange(len(c)) / max(len(c) - 1, 1)
                                for _, c, _, _ in loaded])
    group = consensus(np.asarray(labels), positions)
    # a skill few demonstrations have, always next to a common one of its program: one name
    offsets = np.cumsum([0] + [len(c) for _, c, _, _ in loaded])
    rep = join_occasional([(group[offsets[k]:offsets[k + 1]].tolist(),
                            loaded[k][0]["cut_z"].to_list(), loaded[k][2])
                           for k in range(len(loaded))], cfg.merge_occasional_share)
    group = np.unique([rep[int(g)] for g in group], return_inverse=True)[1].ravel()
    # skills passed between with a jump their own stretches make too: one controller
    if cfg.merge_recurrent_sd > 0:
        rep = join_recurrent([(group[offsets[k]:offsets[k + 1]].tolist(),
                               _jumps(loaded[k][0], lengths[k], cfg),
                               _cut_levels(loaded[k][0])) for k in range(len(loaded))],
                             cfg.merge_recurrent_sd * float(np.sqrt(cfg.motor_noise_scale)))
        group = np.unique([rep[int(g)] for g in group], return_inverse=True)[1].ravel()
    # each demonstration's cuts aligned to the consensus' skill boundaries: its names again
    if math.isfinite(cfg.merge_align_margin):
        entries = [np.asarray(df["levels_in"].to_list(), dtype=np.float64).reshape(df.height, -1)
                   for df, _, _, _ in loaded]
        exits = [np.asarray(df["levels_out"].to_list(), dtype=np.float64).reshape(df.height, -1)
                 for df, _, _, _ in loaded]
        aligned = align_boundaries(
            [group[offsets[k]:offsets[k + 1]].tolist() for k in range(len(loaded))],
            entries, exits, lengths,
            float(np.sqrt(cfg.motor_noise_scale)), margin=cfg.merge_align_margin,
            programs=[p for _, _, p, _ in loaded])
        group = np.unique(np.concatenate(aligned), return_inverse=True)[1].ravel()
    width = max(2, len(str(int(group.max()))))
    out = pl.concat([df.drop("cut_z") for df, _, _, _ in loaded])
    out = out.with_columns(pl.Series("skill", [f"skill-{g:0{width}d}" for g in group],
                                     dtype=pl.String))
    return out.select(list(SEGMENTS_SCHEMA)).cast(SEGMENTS_SCHEMA)


def _jumps(df: pl.DataFrame, lengths: list[int], cfg: SegmentConfig) -> list[bool]:
    """Whether the command jumps at each segment's start, by join_continuous's rule (the
    first segment: False); with --merge-join-z 0 (no cut counts as continuous) every cut."""
    z = df["cut_z"].to_list()
    if cfg.merge_join_z <= 0:
        return [False] + [True] * (len(z) - 1)
    return [False] + [z[i] >= (join_limit(lengths[i - 1] + lengths[i])
                               if cfg.merge_join_by == "length" else cfg.merge_join_z)
                      for i in range(1, len(z))]


def _cut_levels(df: pl.DataFrame) -> np.ndarray:
    """Per segment, the levels around the cut at its start: the mean levels of the last
    steps before it (the segment before's levels_out) and of its first steps (levels_in),
    (S, 2C); row 0 (no cut) zeros."""
    ins = np.asarray(df["levels_in"].to_list(), dtype=np.float64).reshape(df.height, -1)
    outs = np.asarray(df["levels_out"].to_list(), dtype=np.float64).reshape(df.height, -1)
    prev = np.vstack([np.zeros_like(outs[:1]), outs[:-1]])
    return np.hstack([prev, ins])

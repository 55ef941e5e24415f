"""The refine stage: each segment's policy improved by PoWER in the simulator.

`refine(run_dir, cfg, engine, segments=)`:
1. the selection gives, per segment, the chosen, runner-up and worst eligible spaces and
   their fits; `full` (every sensor feature of the library and the chosen space's motor
   program) is fitted here by select's own code (`full.py`);
2. the starts are evaluate's held-out segment starts (`evaluate.stage.start_logs`: logs the
   selection did not read, RUN/evaluate/logs, missing ones recorded);
3. per (segment, space, start in fitted|zero) a learning curve (`loop.run_curves`): rounds
   of noiseless evaluations and explored episodes, every episode evaluate's rollout as an
   engine task (`episode.run_episode`), PoWER's update after each batch (`learner.py`), each
   completed round stored (resume);
4. RUN/refine/: curves.parquet, weights.parquet, summary.parquet, summary.md, figures/.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe import __version__
from sas_pipe.artifacts.features import feature_tables
from sas_pipe.artifacts.selection import (
    Fit,
    checked_run,
    compared,
    load_fits,
    load_phase_level,
    load_selection,
    load_summary,
)
from sas_pipe.closedloop.heldout import run_robot, start_logs
from sas_pipe.digests import code_digest_of, source_closure
from sas_pipe.engine import Engine, EngineConfig
from sas_pipe.errors import BatchError, ConfigError, RunDirError, UnknownNameError
from sas_pipe.fsutil import atomic_output, ensure_writable_dir, remove_stale_temps, update_manifest
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.phases import PhaseLevel
from sas_pipe.model.stats import segment_rewards
from sas_pipe.refine import outputs as O
from sas_pipe.refine.config import FULL_SPACE, RefineConfig
from sas_pipe.refine.episode import EpisodeTask, repeat_weights, run_in_log_order
from sas_pipe.refine.learner import goal_return
from sas_pipe.refine.loop import CurveSpec, Request, Result, Round, run_curves, sigma_factor
from sas_pipe.refine.store import FileRoundStore
from sas_pipe.runlock import locks_run

ROLES = ("chosen", "runner_up", "worst")
# The modules whose code decides a curve's numbers (with everything they import: the rollout,
# the simulator, the robot, the programs): a stored round made by other code is stale.
CODE_ROOTS = ("learner.py", "loop.py", "episode.py")


def goal_reward() -> float:
    """select's goal reward (the +1000 of `segment_rewards` on a segment's last step)."""
    return float(segment_rewards(1)[0] - segment_rewards(2)[0])


@dataclass(frozen=True)
class Space:
    segment: str
    space: str          # chosen, runner_up, worst or full
    fit: Fit


@dataclass
class RefineResult:
    curves: pl.DataFrame
    summary: pl.DataFrame
    out_dir: Path
    figures: list[Path]

    def lines(self) -> list[str]:
        out = [(f"refine: {self.curves.height} evaluations of "
               f"{self.summary.height} curve(s) -> {self.out_dir / O.CURVES_FILE}")]
        for r in self.summary.iter_rows(named=True):
            e = r["episodes_to_threshold"]
            out.append(f"  {r['segment']:<11} {r['space']:<10} {r['abstraction']:<24} "
                       f"{r['start']:<6} success {r['first_success_rate']:.2f} -> "
                       f"{r['last_success_rate']:.2f}, episodes to "
                       f"{100 * O.THRESHOLD:.0f}%: {'-' if e is None else e}")
        return out


def code_sources() -> list[Path]:
    """The source files a stored round's key covers (`CODE_ROOTS` and their import closure)."""
    here = Path(__file__).resolve().parent
    return source_closure([here / name for name in CODE_ROOTS])


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    here = Path(__file__).resolve().parent
    return code_digest_of([here / name for name in CODE_ROOTS])


def select_config(summary: dict) -> SelectConfig:
    """The SelectConfig the selection was made with (selection.json)."""
    conf = dict(summary.get("config", {}))
    for k in ("features_dir", "abstractions"):
        if conf.get(k) is not None:
            conf[k] = Path(conf[k])
    names = {f.name for f in dataclasses.fields(SelectConfig)}
    return SelectConfig(**{k: v for k, v in conf.items() if k in names})


def training_tables(run_dir: Path, scfg: SelectConfig, summary: dict) -> list[Path]:
    files = set(summary.get("files", []))
    return [p for p in feature_tables(run_dir, scfg.features_dir) if p.name in files]


def exploration_sigma(paths: list[Path], segment: str, fit: Fit, explore: float,
                      level: PhaseLevel | None = None) -> np.ndarray:
    """Per motor variable, the per-weight standard deviation that makes the policy's output
    noise at a demonstrated state `explore` x the demonstrated action's RMS in the segment:
    Var(Phi(s) @ eps) = sigma^2 ||Phi(s)||^2, averaged over the segment's training samples,
    Phi the features of the basis the policy (and so the learner) is in."""
    basis = fit.pi_basis
    cols = list(dict.fromkeys([*basis.columns, *fit.motor_columns]))
    if level is None:
        df = (pl.concat([pl.scan_parquet(p).select(["segment", *cols]) for p in paths])
              .filter(pl.col("segment") == segment).collect())
    else:   # a skill of the phase level: the rows of its phases
        df = (pl.concat([pl.scan_parquet(p).select(["phase", *cols]) for p in paths])
              .filter(pl.col("phase").is_in(list(level.members(segment)))).collect())
    if df.height == 0:
        raise RunDirError(paths[0].parent, f"no training samples of segment {segment!r}",
                          "check the selection's feature tables")
    X = df.select([pl.col(c).cast(pl.Float64) for c in basis.columns]).to_numpy()
    phi_sq = float(np.mean(np.sum(basis.dense(X) ** 2, axis=1)))
    A = df.select([pl.col(c).cast(pl.Float64) for c in fit.motor_columns]).to_numpy()
    rms = np.sqrt(np.mean(A ** 2, axis=0))
    # a variable the demonstrator never changed in the segment: explore on the scale of the
    # others (all zero: 1e-3 of a unit), not not at all
    floor = rms[rms > 0].min() if (rms > 0).any() else 1e-3
    rms = np.where(rms > 0, rms, floor)
    return explore * rms / np.sqrt(max(phi_sq, 1e-12))


def spaces_of(run_dir: Path, selection: pl.DataFrame, cfg: RefineConfig,
              segments: Sequence[str], paths: list[Path], scfg: SelectConfig,
              engine: EngineConfig | Engine, level: PhaseLevel | None = None) -> list[Space]:
    fits = load_fits(run_dir)
    out: list[Space] = []
    chosen_motor: dict[str, str] = {}
    for seg in segments:
        roles = [r for r in cfg.spaces if r in ROLES]
        picked = compared(selection, seg, ROLES)
        for role, name, _ in picked:
            if role == "chosen":
                chosen_motor[seg] = fits[(seg, name)].motor
            if role in roles:
                out.append(Space(seg, role, fits[(seg, name)]))
    if FULL_SPACE in cfg.spaces and chosen_motor:
        from sas_pipe.refine.full import fit_full

        for seg, fit in fit_full(paths, scfg, chosen_motor, engine, phases=level).items():
            out.append(Space(seg, FULL_SPACE, fit))
    skills = run_robot(run_dir).skills if level is None else level.names
    order = {s: i for i, s in enumerate(skills)}
    role_order = {r: i for i, r in enumerate((*ROLES, FULL_SPACE))}
    return sorted(out, key=lambda s: (order[s.segment], role_order[s.space]))


def _log_ids(logs: Sequence[Path]) -> list:
    return [(str(p.resolve()), p.stat().st_size, p.stat().st_mtime_ns) for p in logs]


def curve_digest(space: Space, start: str, theta0: np.ndarray, sigma: np.ndarray,
                 cfg: RefineConfig, starts: Sequence[Path],
                 unseen: Sequence[Path] = ()) -> str:
    h = hashlib.sha256()
    for part in (__version__, code_digest(), space.segment, space.space, start,
                 space.fit.abstraction, space.fit.basis.to_json(), list(space.fit.motor_columns),
                 cfg.batch_samples, cfg.n_best, cfg.seed, cfg.horizon_factor, cfg.explore,
                 goal_reward(), _log_ids(starts)):
        h.update(repr(part).encode())
    # the policy's own basis, only when it has one: a fit without is digested as before
    if space.fit.policy_basis is not None:
        h.update(repr(("policy_basis", space.fit.policy_basis.to_json())).encode())
    if cfg.explore_adapt != 1.0:      # likewise the success rule, only when it is on
        h.update(repr(("explore_adapt", float(cfg.explore_adapt))).encode())
    if unseen:                        # and the unseen starts, only when there are some
        h.update(repr(("unseen", _log_ids(unseen))).encode())
    if cfg.repeats != 1:              # and the repeats, only when there are some
        h.update(repr(("repeats", cfg.repeats)).encode())
    h.update(np.ascontiguousarray(theta0, np.float64).tobytes())
    h.update(np.ascontiguousarray(sigma, np.float64).tobytes())
    return h.hexdigest()


def _episode_runner(spaces: list[tuple[Space, str]], starts: list[Path], cfg: RefineConfig,
                    engine: Engine, level: PhaseLevel | None = None):
    g = goal_reward()

    def run(requests: list[Request]) -> list[Result]:
        tasks = []
        for q in requests:
            sp, _ = spaces[q.curve]
            log = starts[q.start]
            tasks.append(EpisodeTask(str(log), sp.segment, sp.fit,
                                     repeat_weights(q.params, q.draw, cfg.seed),
                                     cfg.horizon_factor,
                                     None if level is None else level.members(sp.segment)))
        outs = run_in_log_order(tasks, engine, "refine")
        results: list[Result | None] = [None] * len(tasks)
        failures = {}
        for i, out in enumerate(outs):
            if not out.ok:
                sp, st = spaces[requests[i].curve]
                failures[f"{Path(tasks[i].log).stem}/{sp.segment}/{sp.space}/{st}"] = out.error
                continue
            o = out.result
            ret = goal_return(o.success, o.steps, g)
            results[i] = Result(o.success, ret, -float(o.max_steps), o.steps)
        if failures:
            raise BatchError("refine", failures)
        return results  # type: ignore[return-value]

    return run


def _curve_rows(space: Space, start: str, rounds: list[Round], k: int,
                n_starts: int, adapt: float = 1.0, repeats: int = 1) -> list[dict]:
    rows = []
    for j, r in enumerate(rounds):
        rows.append({"segment": space.segment, "space": space.space,
                     "abstraction": space.fit.abstraction, "motor": space.fit.motor,
                     "start": start, "batch": r.index, "samples": r.index * k,
                     "episode": r.index * k * n_starts * repeats,
                     "success_rate": float(np.mean(r.eval_success)),
                     "mean_return": float(np.mean(r.eval_return)),
                     "n_eval": len(r.eval_success),
                     "explore_success_rate": (float(np.mean(r.success)) if len(r.success)
                                              else None),
                     "explore_best_return": (float(np.max(r.returns)) if len(r.returns)
                                             else None),
                     # the factor on --explore this batch's samples were drawn with
                     "explore_scale": (sigma_factor(rounds[:j], adapt) if len(r.returns)
                                       else None),
                     # theta from the starts the learner never ran (--unseen)
                     "unseen_success_rate": (float(np.mean(r.unseen_success))
                                             if len(r.unseen_success) else None),
                     "unseen_mean_return": (float(np.mean(r.unseen_return))
                                            if len(r.unseen_return) else None),
                     "n_unseen": len(r.unseen_success)})
    return rows


@locks_run("refine")
def refine(run_dir: str | Path, cfg: RefineConfig | None = None,
           engine: EngineConfig | None = None, *,
           segments: Sequence[str] | None = None) -> RefineResult:
    """Learning curves of every asked segment, space and start; write RUN/refine/."""
    cfg = cfg or RefineConfig()
    engine = engine or EngineConfig(progress=False)
    skills = run_robot(run_dir).skills   # the run's robot's skills, in order
    run_dir = checked_run(run_dir, None, skills)
    selection = load_selection(run_dir)        # one-line error if there is no selection
    summary = load_summary(run_dir)
    scfg = select_config(summary)
    # a selection on the phase level: its skills, each run from its first step in the log
    level = load_phase_level(run_dir, summary) if scfg.segments == "phases" else None
    if level is not None:
        skills = level.names
    for name in segments or ():
        if name not in skills:
            raise UnknownNameError("segment", name, skills)
    segs = [s for s in skills if s in (segments or skills)]
    if scfg.reward != "segments":
        raise ConfigError("reward", scfg.reward, "the selection's reward 'segments' (-1 a "
                          "step, the goal reward at the goal): refine has no per-step reward "
                          "column in the simulator")
    paths = training_tables(run_dir, scfg, summary)
    if not paths:
        raise RunDirError(run_dir, "the feature tables the selection read are gone",
                          "run `sas-pipe featurize` and `sas-pipe select` again")
    fit_ids = {Path(f).stem for f in summary.get("files", [])}
    n_pool = cfg.heldout_demos + cfg.unseen if cfg.heldout_demos else 0
    with Engine(engine) as pool:
        logs = [p for p, _ in start_logs(run_dir, n_pool, cfg.heldout_seed, pool, None,
                                            fit_ids)]
        if n_pool and len(logs) < n_pool:
            raise RunDirError(run_dir, f"{len(logs)} held-out demonstration(s), {n_pool} asked "
                              f"(--heldout {cfg.heldout_demos} + --unseen {cfg.unseen})",
                              "record more, or give smaller numbers")
        # the learning starts are the first --heldout by name, as without --unseen
        starts = logs if not n_pool else logs[:cfg.heldout_demos]
        unseen = logs[len(starts):]
        spaces = spaces_of(run_dir, selection, cfg, segs, paths, scfg, pool, level)
        if not spaces:
            raise RunDirError(run_dir, "no eligible space in the chosen segment(s)",
                              "check RUN/selection/selection.parquet")
        out_dir = ensure_writable_dir(run_dir / O.REFINE_DIR)
        remove_stale_temps(out_dir)
        curves: list[tuple[Space, str]] = []
        specs: list[CurveSpec] = []
        for sp in spaces:
            sigma = exploration_sigma(paths, sp.segment, sp.fit, cfg.explore, level)
            for start in cfg.initial:
                theta0 = (np.asarray(sp.fit.w_policy, float) if start == "fitted"
                          else np.zeros_like(sp.fit.w_policy, dtype=float))
                digest = curve_digest(sp, start, theta0, sigma, cfg, starts, unseen)
                curves.append((sp, start))
                specs.append(CurveSpec((sp.segment, sp.space, start), theta0,
                                       np.broadcast_to(sigma, theta0.shape).copy(),
                                       len(starts), digest, float(cfg.explore_adapt),
                                       len(unseen), cfg.repeats))
        store = FileRoundStore(out_dir)
        rounds = run_curves(specs, cfg.batches(len(starts) * cfg.repeats), cfg.batch_samples,
                            cfg.n_best, cfg.seed,
                            _episode_runner(curves, [*starts, *unseen], cfg, pool, level),
                            store)
    rows, weights = [], []
    for (sp, start), rs in zip(curves, rounds):
        rows += _curve_rows(sp, start, rs, cfg.batch_samples, len(starts), cfg.explore_adapt,
                            cfg.repeats)
        weights.append((sp.space, start, dataclasses.replace(sp.fit, w_policy=rs[-1].theta)))
    table = O.curves_frame(rows)
    summ = O.summary_frame(table)
    with atomic_output(out_dir / O.WEIGHTS_FILE) as tmp:
        O.weights_frame(weights).write_parquet(tmp)
    with atomic_output(out_dir / O.SUMMARY_FILE) as tmp:
        summ.write_parquet(tmp)
    with atomic_output(out_dir / O.SUMMARY_MD) as tmp:
        tmp.write_text("# refine\n\n" + O.markdown_table(summ))
    figures = O.write_figures(table, out_dir)
    path = out_dir / O.CURVES_FILE
    with atomic_output(path) as tmp:       # last: its presence marks a complete refine
        table.write_parquet(tmp)
    update_manifest(run_dir, "refine", {
        "version": __version__, "config": cfg.to_dict(), "segments": segs,
        "starts": [p.stem for p in starts], "unseen_starts": [p.stem for p in unseen],
        "episodes_to_threshold": {f"{r['segment']}/{r['space']}/{r['start']}":
                                  r["episodes_to_threshold"] for r in summ.iter_rows(named=True)},
    })
    return RefineResult(table, summ, out_dir, figures)


def markdown(run_dir: str | Path) -> str:
    """The summary table of a refined run (docs/refine.md's table)."""
    return O.markdown_table(O.summary_frame(O.load_curves(run_dir)))



"""Would the grasp work as sub-skills if a sensor told the arm each phase's set-point in joint
angles? The oracle_state study's approach (studies/oracle_state/run.py) at the phase level.

    python studies/grasp_phase_target/run.py RUN_DIR OUT_DIR [--demos 10] [--workers 2]
        [--policy-basis B] [--actions A] [--horizon-factor 1.5] [--starts DIR]
        [--only whole,phases]

RUN_DIR: a run with training logs, feature tables and held-out logs (RUN/evaluate/logs, from
`sas-pipe evaluate`). OUT_DIR (made, or reused) gets:

- OUT/features: the run's tables, the grasp segment's rows only (the other segments' fits do
  not depend on them), with eight simulator-truth columns read along each training
  demonstration's replay (its logged commands from the saved grasp start, before each step's
  command, as the table's row of that step is):
      s.oracle.pose.pre_{q0,q1,q2,wrist}  Demonstrator.ik(the pre-grasp point, wrist 0) minus
                                          the arm's joints: grasp.reach's set-point
      s.oracle.pose.hub_{q0,q1,q2,wrist}  Demonstrator.ik(the hub's grasp point, wrist 0) minus
                                          the joints: grasp.insert's (and close's) set-point,
                                          oracle_state's `grasp_hub_ik`
  Both are functions of the state alone (not of the phase), so one sensor serves every skill.
- OUT/abstractions.toml: the packaged library's HandleBlob@arm and ArmHandleBlob, and the
  spaces OraclePre, OracleHub, OraclePre+X, OracleHub+X for X in those two (motor: arm).
- OUT/recorded and OUT/phases: the tables selected with select's defaults, at the recorded level
  (the whole grasp one skill) and with --segments phases (reach, insert, close).

Then, from the first --demos held-out grasp starts (the demonstrator's saved grasp start):
- whole grasp (recorded level): evaluate's `rollout` of each space's fit.
- phases chained: evaluate's `run_chain` over the phase level's grasp skills, each skill's
  space given by a configuration: `phase` (reach OraclePre+X, insert and close OracleHub+X),
  `whole` (every phase OracleHub+X: the whole-grasp target only) and `library` (every phase X).
Each skill ends at its goal test (the robot's: where the demonstrator ends that phase; the
last, the grasp's), or fails the episode at its horizon. With the linear policy basis it also
prints each oracle-only fit's rest point (`rest_point`): where its policy stops moving the arm.

The diagnostic sensor program (registered by main() only) computes the columns from the
simulator's state at each step of a rollout or chain. run_chain has no observer hook (rollout
has one), so the study wraps the name restore_segment_start in the rollout and chain modules
to see the episode they restore; nothing else of the package is changed. Nothing in the
package uses these columns.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import ClassVar

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

# after the path: benchmarks/select.py would shadow the standard library `select`
import subprocess

import numpy as np
import polars as pl

from sas_pipe.constants import RANGES_METADATA_KEY
from sas_pipe.programs.program import ROLE_JOINT_STATES, Program, Range
from sas_pipe.programs.registry import SENSORS

SEGMENT = "grasp"
JOINTS = ("q0", "q1", "q2", "wrist")
COLUMNS = tuple(f"{t}_{j}" for t in ("pre", "hub") for j in JOINTS)
RANGES: dict[str, Range] = {c: (-3.0, 3.0) for c in COLUMNS}
BASES = ("HandleBlob@arm", "ArmHandleBlob")
SENSORS_OF = {"OraclePre": ["s.oracle.pose.pre_*"], "OracleHub": ["s.oracle.pose.hub_*"]}


def truth(ep, error_m: np.ndarray | None = None) -> list[float]:
    """The eight columns at the episode's state: IK(pre-grasp point) - q, IK(hub point) - q;
    error_m: both points moved by this vector in the base frame first (a sensor's error)."""
    from sas_pipe.robot.spangle.demonstrator import GRASP_DEPTH_M, PREGRASP_BACK_M
    d, w, q = ep.demo, ep.world, ep.robot.arm_positions()
    shift = 0.0 if error_m is None else ep.robot.link_matrix("base_link")[1] @ error_m
    pre = d.ik(w.handle_grasp_point(GRASP_DEPTH_M + PREGRASP_BACK_M) + shift, 0.0) - q
    hub = d.ik(w.handle_grasp_point(GRASP_DEPTH_M) + shift, 0.0) - q
    return [float(v) for v in (*pre, *hub)]


class _Truth:
    """The episode the running rollout or chain restored, and what the sensor read there."""
    ep = None
    seen: ClassVar[list[list[float]]] = []
    error_m: np.ndarray | None = None    # --point-error-mm: the rollouts' sensor only


class OracleSensor(Program):
    """s.oracle.pose.*: `truth` of the simulator's state. Registered by main() only."""

    name = "oracle"
    kind = "sensor"
    roles = (ROLE_JOINT_STATES,)     # fed every step; the values come from the simulator
    bindings = ("pose",)

    def _ranges(self) -> dict[str, Range]:
        return dict(RANGES)

    def update(self, role, msg) -> None:
        pass

    def feature_values(self) -> list[float | None]:
        v = truth(_Truth.ep, _Truth.error_m)
        _Truth.seen.append(v)
        return v


def watch_restores() -> None:
    """Wrap restore_segment_start where rollout and run_chain call it, so the sensor reads the
    episode they restore."""
    from sas_pipe.closedloop import chain, rollout, startstate
    inner = startstate.restore_segment_start

    def restore(log, segment):
        ep = inner(log, segment)
        _Truth.ep, _Truth.seen = ep, []
        return ep
    chain.restore_segment_start = restore
    rollout.restore_segment_start = restore


def load_start_log(path: str | Path):
    """A log's saved start states and its demonstrated track, as evaluate reads them."""
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.startstate import read_demo_log

    log = read_demo_log(path)
    n = max(s.last_step for s in log.spans.values()) + 1
    return log, read_track(log.path, log.record_config().control_rate_hz, n)


def demonstrated_truth(log, track) -> dict[int, list[float]]:
    """step -> `truth` along the demonstration's grasp, its logged commands replayed from the
    saved start, read before each step's command."""
    from sas_pipe.closedloop.rollout import apply_logged_command
    from sas_pipe.closedloop.startstate import restore_segment_start
    span = log.spans[SEGMENT]
    ep = restore_segment_start(log, SEGMENT)
    try:
        out = {}
        for step in range(span.first_step, span.last_step + 1):
            out[step] = truth(ep)
            apply_logged_command(ep, track, step)
        return out
    finally:
        ep.close()


def write_tables(run: Path, out: Path) -> None:
    """OUT/features: the run's grasp rows with the oracle columns and their declared ranges."""
    ranges_new = {f"s.oracle.pose.{c}": list(r) for c, r in RANGES.items()}
    (out / "features").mkdir(parents=True, exist_ok=True)
    for path in sorted((run / "logs").glob("*.mcap")):
        table = run / "features" / f"{path.stem}.parquet"
        dest = out / "features" / table.name
        if dest.exists():
            continue
        log, track = load_start_log(str(path))
        values = demonstrated_truth(log, track)
        df = pl.read_parquet(table).filter(pl.col("segment") == SEGMENT)
        rows = [values[s] for s in df["step"].to_list()]
        df = df.with_columns([pl.Series(c, [v[k] for v in rows], dtype=pl.Float64)
                              for k, c in enumerate(ranges_new)])
        meta = dict(pl.read_parquet_metadata(table))
        ranges = json.loads(meta[RANGES_METADATA_KEY])
        ranges.update(ranges_new)
        meta[RANGES_METADATA_KEY] = json.dumps(ranges)
        tmp = dest.with_suffix(".tmp")
        df.write_parquet(tmp, compression="zstd", statistics=True, metadata=meta)
        tmp.rename(dest)


def write_library(out: Path) -> Path:
    """The packaged library's program parameters and BASES, with the oracle spaces."""
    import tomllib

    from sas_pipe.data_files import data_path
    text = Path(data_path("abstractions.toml")).read_text()
    lib = {a["name"]: a for a in tomllib.loads(text)["abstraction"]}
    # the parameter tables stay; every [[abstraction]] block goes, BASES come back below
    text = re.sub(r"\[\[abstraction\]\]\n(?:(?!\[)[^\n]*\n)*", "", text)
    spaces = {b: lib[b]["sensors"] for b in BASES} | dict(SENSORS_OF)
    for o, cols in SENSORS_OF.items():
        for b in BASES:
            spaces[f"{o}+{b}"] = [*cols, *lib[b]["sensors"]]
    for name, sensors in spaces.items():
        text += (f'\n[[abstraction]]\nname = "{name}"\nsensors = {json.dumps(sensors)}\n'
                 'motor = "arm"\n')
    path = out / "abstractions.toml"
    path.write_text(text)
    assert len(tomllib.loads(text)["abstraction"]) == len(spaces)
    return path


def select(out: Path, level: str, lib: Path, workers: int, policy_basis: str | None,
           actions: str | None = None) -> Path:
    """OUT/<level>: the tables selected at `level` (select's defaults otherwise)."""
    run = out / level
    run.mkdir(exist_ok=True)
    for name in ("features", "logs"):
        if not (run / name).exists():
            (run / name).symlink_to(out / name)
    if not (run / "selection").exists():
        cmd = [str(Path(sys.executable).parent / "sas-pipe"), "select", str(run),
               "--abstractions", str(lib), "--workers", str(workers), "--segments", level]
        if policy_basis:
            cmd += ["--policy-basis", policy_basis]
        if actions:
            cmd += ["--actions", actions]
        print(" ".join(cmd), flush=True)
        subprocess.run(cmd, check=True)
    return run


def configurations(level) -> dict[str, list[tuple[str, str]]]:
    """name -> [(skill, space)] of the grasp's phase skills, in order."""
    skills = [n for n in level.names if level.segment(n) == SEGMENT]
    out = {}

    def reach(s):
        return s.split(".", 1)[1].split("+")[0] == "reach"
    for b in BASES:
        out[f"phase {b}"] = [(s, f"OraclePre+{b}" if reach(s) else f"OracleHub+{b}")
                             for s in skills]
        out[f"whole {b}"] = [(s, f"OracleHub+{b}") for s in skills]
        out[f"library {b}"] = [(s, b) for s in skills]
    out["phase oracle alone"] = [(s, "OraclePre" if reach(s) else "OracleHub") for s in skills]
    out["whole oracle alone"] = [(s, "OracleHub") for s in skills]
    return out


def rest_point(fit, target: str, gripper_m: float) -> np.ndarray:
    """Where a fit of the oracle columns alone comes to rest: the error e* (rad, per joint, in
    `target`'s columns) at which its policy, with the arm's velocity levels at zero and the
    gripper's at `gripper_m`, changes no joint's velocity (a(e*, m) = 0 for the four joints;
    the policy is affine in e for the linear basis: solved from five evaluations). Zero
    where the fit would stop at the set-point."""
    cols = list(fit.pi_basis.columns)

    def a(e):
        row = dict.fromkeys(cols, 0.0) | {"m.arm.gripper": gripper_m}
        row |= {f"s.oracle.pose.{target}_{j}": float(v) for j, v in zip(JOINTS, e)}
        return fit.policy(pl.DataFrame({c: [v] for c, v in row.items()}))[0][:4]
    c = a(np.zeros(4))
    jac = np.stack([a(np.eye(4)[k]) - c for k in range(4)], axis=1)
    return np.linalg.solve(jac, -c)


def _fmt(v) -> str:
    return " ".join(f"{c} {x:+.3f}" for c, x in zip(COLUMNS, v))


def run_whole(task):
    """One whole-grasp rollout: (demo_id, success, steps, residual, `truth` at its end)."""
    run, log_path, space, horizon = task
    from sas_pipe.artifacts.selection import load_fits
    from sas_pipe.closedloop.rollout import rollout
    log, track = load_start_log(log_path)
    seen = []
    res = rollout(log, track, SEGMENT, load_fits(run)[(SEGMENT, space)], horizon_factor=horizon,
                  observer=lambda i, ep: seen.append(truth(ep)))
    return log.demo_id, bool(res.success), res.steps, res.residual, seen[-1]


def run_phases(task):
    """One chained grasp: (demo_id, [(skill, reached, steps, max, residual, the truth the
    oracle program read at the skill's last step, None without it)])."""
    run, log_path, skills, horizon = task
    from sas_pipe.artifacts.selection import load_fits, load_phase_level
    from sas_pipe.closedloop.chain import run_chain
    log, track = load_start_log(log_path)
    fits = load_fits(run)
    outs = run_chain(log, track, [(s, fits[(s, a)]) for s, a in skills], horizon_factor=horizon,
                     level=load_phase_level(run))
    first = outs[0].start_step
    rows = []
    for o in outs:
        # the truth the sensor read at the skill's last step (its state before the end's)
        at = (None if o.end_step is None or not _Truth.seen
              else _Truth.seen[max(o.end_step - first - 1, 0)])
        rows.append((o.segment, bool(o.reached), None if o.end_step is None
                     else o.end_step - o.start_step, o.max_steps, o.residual, at))
    return log.demo_id, rows


def setup(error_m: np.ndarray | None = None) -> None:
    """In every process that rolls out: the oracle program registered (the rollouts'
    featurizers find its columns), its error set and the restores watched."""
    SENSORS.register(OracleSensor)
    _Truth.error_m = error_m
    watch_restores()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--demos", type=int, default=10)
    ap.add_argument("--starts", type=Path, default=None,
                    help="a folder of held-out logs to start from (default RUN/evaluate/logs)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--policy-basis", default=None,
                    help="select's --policy-basis for both levels (default: select's default)")
    ap.add_argument("--actions", default=None, choices=("increment", "absolute"),
                    help="select's --actions for both levels (default: select's default)")
    ap.add_argument("--horizon-factor", type=float, default=1.5,
                    help="each skill's horizon, in its demonstrated length (evaluate's 1.5)")
    ap.add_argument("--point-error-mm", default=None,
                    help="x,y,z: the rollouts' oracle points moved by this in the base frame "
                         "(a sensor's constant error; the training tables keep the truth)")
    ap.add_argument("--configs", default="",
                    help="comma-separated phase configurations to run (default all)")
    ap.add_argument("--only", default="", help="comma-separated: whole, phases (default both)")
    args = ap.parse_args()
    run, out = args.run_dir.resolve(), args.out_dir.resolve()
    out.mkdir(parents=True, exist_ok=True)
    error = (None if args.point_error_mm is None
             else np.array([float(v) for v in args.point_error_mm.split(",")]) / 1e3)
    setup(error)
    t0 = time.monotonic()
    write_tables(run, out)
    if not (out / "logs").exists():
        (out / "logs").symlink_to(run / "logs")
    tables = pl.concat([pl.read_parquet(t) for t in sorted((out / "features").glob("*.parquet"))])
    for j in JOINTS[:3]:
        # reach's set-point against the hub's: a near-constant shift is one a fit's constant
        # term absorbs
        d = tables[f"s.oracle.pose.pre_{j}"] - tables[f"s.oracle.pose.hub_{j}"]
        print(f"training rows: pre_{j} - hub_{j} mean {d.mean():+.4f} std {d.std():.4f} rad; "
              f"hub_{j} std {tables[f's.oracle.pose.hub_{j}'].std():.4f}")
    lib = write_library(out)
    rec = select(out, "recorded", lib, args.workers, args.policy_basis, args.actions)
    ph = select(out, "phases", lib, args.workers, args.policy_basis, args.actions)
    print(f"tables and select: {time.monotonic() - t0:.0f} s", flush=True)
    from sas_pipe.artifacts.selection import load_phase_level, load_selection
    for r in (rec, ph):
        sel = load_selection(r).filter(pl.col("segment").str.starts_with(SEGMENT)
                                       & pl.col("eligible"))
        for seg in sorted(set(sel["segment"])):
            print(f"{r.name} {seg} heldout ranks:", ", ".join(
                f"{a} {k}" for a, k in sel.filter(pl.col("segment") == seg).sort("rank")
                .select("abstraction", "rank").iter_rows()))
    if (args.policy_basis or "linear") == "linear" and (args.actions or "increment") == "increment":
        from sas_pipe.artifacts.selection import load_fits
        for r in (rec, ph):
            fits = load_fits(r)
            for seg, space in sorted(fits):
                if space in SENSORS_OF and seg.startswith(SEGMENT):
                    # the gripper's level the skill runs at: open, but closed in the close
                    grip = 0.0 if seg.endswith("close") else 0.07
                    e = rest_point(fits[(seg, space)], space[len("Oracle"):].lower(), grip)
                    print(f"rest point of {r.name} {seg} {space} (gripper level {grip}): "
                          + " ".join(f"{j} {v:+.4f}" for j, v in zip(JOINTS, e)))
    starts = args.starts.resolve() if args.starts else run / "evaluate" / "logs"
    logs = [str(p) for p in sorted(starts.glob("*.mcap"))[:args.demos]]
    only = set(args.only.split(",")) if args.only else {"whole", "phases"}
    # spawned, not forked: a fork after polars' threads ran can deadlock the child
    pool = ProcessPoolExecutor(args.workers, mp_context=get_context("spawn"), initializer=setup,
                               initargs=(error,))
    if "whole" in only:
        spaces = [*BASES, *SENSORS_OF, *(f"{o}+{b}" for o in SENSORS_OF for b in BASES)]
        for space in spaces:
            res = list(pool.map(run_whole, [(rec, p, space, args.horizon_factor) for p in logs]))
            print(f"whole grasp {space}: {sum(r[1] for r in res)}/{len(res)}"
                  f"  ({time.monotonic() - t0:.0f} s)")
            for demo, ok, steps, resid, v in res:
                print(f"    {demo} {'ok  ' if ok else 'fail'} steps {steps:4d} residual "
                      f"{resid:.4f} last {_fmt(v)}", flush=True)
    if "phases" in only:
        wanted = set(args.configs.split(",")) if args.configs else None
        for name, skills in configurations(load_phase_level(ph)).items():
            if wanted is not None and name not in wanted:
                continue
            res = list(pool.map(run_phases, [(ph, p, skills, args.horizon_factor) for p in logs]))
            per = [sum(rows[k][1] for _, rows in res) for k in range(len(skills))]
            print(f"phases {name} ({', '.join(f'{s} {a}' for s, a in skills)}): reached "
                  + ", ".join(f"{s} {n}/{len(res)}" for (s, _), n in zip(skills, per))
                  + f"; grasp {per[-1]}/{len(res)}  ({time.monotonic() - t0:.0f} s)")
            for demo, rows in res:
                print(f"    {demo} " + " | ".join(
                    f"{s.split('.', 1)[1]} {'ok' if ok else ('--' if n is None else 'no')}"
                    + ("" if n is None else f" {n}/{mx} r {r:.4f}") for s, ok, n, mx, r, _ in rows),
                    flush=True)
                for s, ok, n, _, _, v in rows:
                    if v is not None and not ok:
                        print(f"        {s} end {_fmt(v)}")
    pool.shutdown()


if __name__ == "__main__":
    main()

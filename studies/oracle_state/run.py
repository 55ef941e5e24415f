"""Is a segment's closed-loop failure the sensors' or the fit's? The same fit, given the true
state it needs as extra sensor columns.

    python studies/oracle_state/run.py RUN_DIR OUT_DIR [--truth approach] [--placebo]
        [--demos 10] [--also SPACE,...] [--policy-basis B] [--actions A] [--workers 2]

RUN_DIR: a run with training logs, feature tables, a selection and held-out logs
(RUN/evaluate/logs, from `sas-pipe evaluate`). OUT_DIR (made, or reused) gets a copy of the
run's feature tables with `s.oracle.pose.*` columns on the segment's rows (null elsewhere),
read from the simulator along each training demonstration's replay (its logged commands from
the saved segment start, before each step's command, as the table's row of that step is):

    approach          ex, ey: the approach goal (`Demonstrator.approach_goal`, the point the
                      goal test uses) minus the base's x, y; heading: the base's yaw off the
                      door normal
    approach_heading  heading alone
    grasp             the hub's grasp point minus the gripper's, in the base frame
    grasp_command     the demonstrator run beside the state as a shadow (its controller state
                      restored from the log, `Demonstrator.step` on the true state, nothing
                      sent): the 4 joint velocities it would send, and its gripper set-point
    grasp_pid_raw     the same before its PID scales the command to the velocity limits
    grasp_target      its PID set-point minus the joints' angles, and its gripper set-point
    grasp_hub_ik      the inverse kinematics of the hub's grasp point minus the joints' angles

and an abstraction library that is the packaged one plus `Oracle` (these columns alone) and
`Oracle+<chosen>` (them and the run's chosen space's sensors), with the chosen space's motor
program. `sas-pipe select` with its defaults fits every space on the copy; the two oracle spaces,
the chosen one and `--also` are rolled out from the first `--demos` held-out starts by
evaluate's own `rollout`, with a diagnostic sensor program (registered by main() only) that
computes the same columns from the simulator's state at each step. `--placebo`: the columns
hold their value at the segment's start throughout (the start's information, no feedback).

Nothing in the package uses these columns: they exist only here, to ask one question. If the
fit succeeds closed loop when it is given what the demonstrator steers by, the library's
sensors are why it fails; if it fails even then, the fit (its actions, its basis, its data) is.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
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


def load_start_log(path: str | Path):
    """A log's saved start states and its demonstrated track, as evaluate reads them."""
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.startstate import read_demo_log

    log = read_demo_log(path)
    n = max(s.last_step for s in log.spans.values()) + 1
    return log, read_track(log.path, log.record_config().control_rate_hz, n)

def _approach_context(ep, _log):
    return ep.demo.approach_goal()    # the point the goal test uses, fixed for the segment


def _approach_truth(ep, goal, _i) -> list[float]:
    from sas_pipe.robot.spangle.robot import wrap_angle
    pos, yaw = ep.robot.base_pose()
    return [goal[0] - pos[0], goal[1] - pos[1], float(wrap_angle(yaw))]


def _grasp_truth(ep, _ctx, _i) -> list[float]:
    from sas_pipe.robot.spangle import task
    from sas_pipe.robot.spangle.demonstrator import GRASP_DEPTH_M
    _, rot = ep.robot.link_matrix("base_link")
    d = ep.world.handle_grasp_point(GRASP_DEPTH_M) - task.grasp_point(ep.robot)
    return list(rot.T @ d)


def _shadow_context(ep, log):
    # the demonstrator's saved controller state at the segment's start (a rollout's restore
    # leaves it out), and step i -> the values (the shadow must step once per step)
    return {"controller": log.states["grasp"][1]["demonstrator"]}


def shadow_step(ep, controller: dict, i: int) -> dict[str, list[float]]:
    """One step of the demonstrator run beside the state, commanding nothing: at step i of the
    segment (i = 0 restores its saved `controller` state first), `Demonstrator.step` computes its
    command and moves its phase on the true state; the rollout never sends it. Every shadow
    truth of the state it leaves, by TRUTHS kind:
    grasp_command: the arm command it would send (4 joint velocities) and its gripper
    set-point, the increments' exact target (a = these - m); grasp_pid_raw: the same before its
    PID scales the command vector down to the joints' velocity limits; grasp_target: its PID
    set-point minus the joints' angles (4) and its gripper set-point, what the PID steers by,
    phase included; grasp_hub_ik: the inverse kinematics of the hub's grasp point minus the
    joints' angles (before the step), the insert's final set-point without the phases. One call
    per state: a second would move its phase twice."""
    from sas_pipe.robot.spangle.demonstrator import GRASP_DEPTH_M, KD, KI, KP
    d, q = ep.demo, ep.robot.arm_positions()
    if i == 0:
        d.load_state_dict(controller)
    hub_ik = list(d.ik(ep.world.handle_grasp_point(GRASP_DEPTH_M), 0.0) - q)
    before = d.pid.prev_error
    cmd = d.step(i)
    err = d.pid.prev_error
    deriv = np.zeros(4) if before is None else (err - before) / d.pid.dt
    grip = [cmd.gripper_target_m]
    return {"grasp_command": list(cmd.arm_rad_s) + grip,
            "grasp_pid_raw": list(KP * err + KI * d.pid.integral + KD * deriv) + grip,
            "grasp_target": list(cmd.arm_target_rad - q) + grip,
            "grasp_hub_ik": hub_ik}


def _shadow(kind: str):
    """TRUTHS kind's values from `shadow_step`, computed once per step of the segment."""
    def truth(ep, cache, i) -> list[float]:
        if i not in cache:
            cache[i] = shadow_step(ep, cache["controller"], i)[kind]
        return cache[i]
    return truth


_JOINTS = ("q0", "q1", "q2", "wrist")
_SHADOW_RANGES = {f"d{j}": (-3.0, 3.0) for j in _JOINTS} | {"gripper": (0.0, 0.08)}
# truth kind -> (segment, columns of s.oracle.pose.* with their declared ranges, context at
# the segment's start, the true values at a state: fn(ep, context, step i of the segment))
TRUTHS = {
    # the base relative to the approach goal: along the door normal, off the hub's line, yaw
    "approach": ("approach",
                 {"ex": (-0.5, 5.0), "ey": (-1.0, 1.0), "heading": (-math.pi, math.pi)},
                 _approach_context, _approach_truth),
    # the yaw alone: is the heading what the library's spaces lack?
    "approach_heading": ("approach", {"heading": (-math.pi, math.pi)}, _approach_context,
                         lambda ep, goal, i: _approach_truth(ep, goal, i)[2:]),
    # the hub's grasp point minus the gripper's, in the base frame
    "grasp": ("grasp", {"dx": (-1.0, 1.0), "dy": (-1.0, 1.0), "dz": (-1.0, 1.0)},
              lambda ep, log: None, _grasp_truth),
    "grasp_command": ("grasp", dict(_SHADOW_RANGES), _shadow_context, _shadow("grasp_command")),
    "grasp_target": ("grasp", dict(_SHADOW_RANGES), _shadow_context, _shadow("grasp_target")),
    "grasp_pid_raw": ("grasp", {f"u{j}": (-30.0, 30.0) for j in _JOINTS} | {"gripper": (0.0, 0.08)},
                      _shadow_context, _shadow("grasp_pid_raw")),
    "grasp_hub_ik": ("grasp", {f"d{j}": (-3.0, 3.0) for j in _JOINTS}, _shadow_context,
                     _shadow("grasp_hub_ik")),
}


class _Truth:
    """The episode a rollout runs in and its segment context, set by the rollout's observer."""
    ep = None
    ctx = None
    i = 0
    fn = None
    ranges: ClassVar[dict[str, Range]] = {}


def held_at_start(fn):
    """The placebo of `fn`: its value at the segment's start, held for the whole segment (it
    names the start's geometry, as the truth does at step 0, and never tracks progress)."""
    def context(ep, log, inner_context):
        ctx = inner_context(ep, log)
        return ctx, fn(ep, ctx, 0)
    return context, lambda ep, ctx, i: ctx[1]


class OracleSensor(Program):
    """s.oracle.pose.*: the segment's true state (TRUTHS), read from the simulator. Registered
    by main() only: importing this module leaves the package's programs as they are."""

    name = "oracle"
    kind = "sensor"
    roles = (ROLE_JOINT_STATES,)     # fed every step; the values come from the simulator
    bindings = ("pose",)

    def _ranges(self) -> dict[str, Range]:
        return dict(_Truth.ranges)

    def update(self, role, msg) -> None:
        pass

    def feature_values(self) -> list[float | None]:
        return _Truth.fn(_Truth.ep, _Truth.ctx, _Truth.i)


def demonstrated_truth(log, track, kind: str) -> dict[int, list[float]]:
    """step -> the true values along the demonstration's segment: its logged commands replayed
    from the saved start (the replay reproduces the logged path), read before each step's
    command, as the table's row of that step is."""
    from sas_pipe.closedloop.rollout import apply_logged_command
    from sas_pipe.closedloop.startstate import restore_segment_start
    segment, _, context, fn = TRUTHS[kind]
    span = log.spans[segment]
    ep = restore_segment_start(log, segment)
    try:
        ctx, out = context(ep, log), {}
        for i, step in enumerate(range(span.first_step, span.last_step + 1)):
            out[step] = fn(ep, ctx, i)
            apply_logged_command(ep, track, step)
        return out
    finally:
        ep.close()


def truth_rollout(log, track, fit, kind: str, truth_of, placebo: bool = False):
    """evaluate's rollout of `fit` from the log's segment start, the oracle program reading
    TRUTHS[kind] (set up by main) there: (RolloutResult, the true values `truth_of` gives at
    every state it visits). The context is made afresh from this rollout's own restored start
    (the shadow demonstrator's state and its per-step values belong to this rollout alone)."""
    from sas_pipe.closedloop import rollout as R
    truths = []

    def observer(i, ep):
        if i == 0:
            _Truth.ctx = TRUTHS[kind][2](ep, log)
        _Truth.ep, _Truth.i = ep, i
        truths.append(truth_of(ep, _Truth.ctx[0] if placebo else _Truth.ctx, i))
    res = R.rollout(log, track, TRUTHS[kind][0], fit, horizon_factor=1.5, observer=observer)
    return res, truths


def write_tables(run: Path, out: Path, kind: str) -> None:
    """OUT/features: the run's tables with the oracle columns (null outside the segment) and
    their declared ranges."""

    ranges_new = {f"s.oracle.pose.{c}": list(r) for c, r in TRUTHS[kind][1].items()}
    (out / "features").mkdir(parents=True, exist_ok=True)
    for path in sorted((run / "logs").glob("*.mcap")):
        table = run / "features" / f"{path.stem}.parquet"
        dest = out / "features" / table.name
        if dest.exists():
            continue
        log, track = load_start_log(str(path))
        truth = demonstrated_truth(log, track, kind)
        df = pl.read_parquet(table)
        vals = [truth.get(s) for s in df["step"].to_list()]
        df = df.with_columns([pl.Series(c, [None if v is None else v[k] for v in vals],
                                        dtype=pl.Float64)
                              for k, c in enumerate(ranges_new)])
        meta = dict(pl.read_parquet_metadata(table))
        ranges = json.loads(meta[RANGES_METADATA_KEY])
        ranges.update(ranges_new)
        meta[RANGES_METADATA_KEY] = json.dumps(ranges)
        tmp = dest.with_suffix(".tmp")
        df.write_parquet(tmp, compression="zstd", statistics=True, metadata=meta)
        tmp.rename(dest)


def write_library(out: Path, chosen: str) -> tuple[Path, list[str]]:
    """The packaged library plus `Oracle` and `Oracle+<chosen>` (the chosen space's sensors
    and the oracle columns), both with the chosen space's motor program."""
    import tomllib

    from sas_pipe.data_files import data_path
    text = Path(data_path("abstractions.toml")).read_text()
    lib = {a["name"]: a for a in tomllib.loads(text)["abstraction"]}
    motor = lib[chosen]["motor"]
    spaces = {"Oracle": ["s.oracle.pose.*"],
              f"Oracle+{chosen}": ["s.oracle.pose.*", *lib[chosen]["sensors"]]}
    for name, sensors in spaces.items():
        text += (f'\n[[abstraction]]\nname = "{name}"\nsensors = {json.dumps(sensors)}\n'
                 f'motor = "{motor}"\n')
    path = out / "abstractions.toml"
    path.write_text(text)
    return path, list(spaces)


def main() -> None:
    from sas_pipe.artifacts.selection import chosen, load_fits, load_selection

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--truth", default="approach", choices=sorted(TRUTHS),
                    help="which true quantity (its segment: the name's first part)")
    ap.add_argument("--demos", type=int, default=10)
    ap.add_argument("--also", default="", help="more spaces to roll out (comma-separated)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--policy-basis", default=None,
                    help="select's --policy-basis for the copy (default: select's default)")
    ap.add_argument("--actions", default=None, choices=("increment", "absolute"),
                    help="select's --actions for the copy (default: select's default)")
    ap.add_argument("--placebo", action="store_true",
                    help="the columns hold the truth at the segment's start, not at each step")
    args = ap.parse_args()
    run, out, kind = args.run_dir.resolve(), args.out_dir.resolve(), args.truth
    segment, ranges, context, truth_of = TRUTHS[kind]   # truth_of: what the end is printed by
    if args.placebo:
        wrapped_context, wrapped_fn = held_at_start(truth_of)
        TRUTHS[kind] = (segment, ranges, lambda ep, log: wrapped_context(ep, log, context),
                        wrapped_fn)
    _Truth.ranges, _Truth.fn = ranges, TRUTHS[kind][3]
    SENSORS.register(OracleSensor)     # the rollouts' featurizer finds the oracle columns
    t0 = time.monotonic()
    write_tables(run, out, kind)
    lib, spaces = write_library(out, chosen(run)[segment])
    if not (out / "logs").exists():
        (out / "logs").symlink_to(run / "logs")
    if not (out / "selection").exists():
        # select's defaults (the run's, if it was selected with them)
        cmd = [str(Path(sys.executable).parent / "sas-pipe"), "select", str(out),
               "--abstractions", str(lib), "--workers", str(args.workers)]
        if args.policy_basis:
            cmd += ["--policy-basis", args.policy_basis]
        if args.actions:
            cmd += ["--actions", args.actions]
        print(" ".join(cmd), flush=True)
        subprocess.run(cmd, check=True)
    print(f"tables and select: {time.monotonic() - t0:.0f} s", flush=True)
    sel = load_selection(out).filter((pl.col("segment") == segment) & pl.col("eligible"))
    print(f"{segment}, heldout ranks in the oracle run:",
          ", ".join(f"{a} {r}" for a, r in sel.sort("rank").select("abstraction", "rank")
                    .iter_rows()))
    fits = load_fits(out)
    logs = sorted((run / "evaluate" / "logs").glob("*.mcap"))[:args.demos]
    loaded = [load_start_log(str(p)) for p in logs]
    names = spaces + [chosen(run)[segment]] + [a for a in args.also.split(",") if a]
    for name in names:
        fit = fits[(segment, name)]
        wins, rows = 0, []
        for log, track in loaded:
            res, truths = truth_rollout(log, track, fit, kind, truth_of, args.placebo)
            wins += res.success
            rows.append(f"{log.demo_id} {'ok  ' if res.success else 'fail'} steps {res.steps:4d}"
                        f" residual {res.residual:.4f} end truth "
                        + " ".join(f"{c} {v:+.4f}" for c, v in zip(_Truth.ranges, truths[-1])))
        print(f"{segment} {name}: {wins}/{len(loaded)}  ({time.monotonic() - t0:.0f} s)")
        for r in rows:
            print("   ", r, flush=True)


if __name__ == "__main__":
    main()

"""Why push.push and push.let_go fail chained after the learned grasp, turn and reposition
phases, though each succeeds from the demonstrator's own start of it.

    python studies/push_chain/run.py RUN_DIR LOG ... [--goal-test demonstrator|derived]
        [--put-back SKILL:QUANTITY ...] [--horizon 1.5] [--out FILE.parquet]

RUN_DIR: a run selected with `select --segments phases`; LOG: held-out start logs (sas-pipe
recordings with saved states, e.g. RUN/evaluate/logs/demo-002000.mcap). Per start:

1. **C**, the chain: the chosen spaces' policies from grasp.reach to traverse.clear+drive,
   evaluate's own `closedloop.chain.run_chain` (goal tests as --goal-test: the demonstrator's
   rules, or derived from the training demonstrations' end states, RUN/evaluate/goal_tests.json),
   an observer reading the true state at every step of push.push and push.let_go.
2. **D**, the demonstrator's own start of push.push and of push.let_go (the log's commands run
   from the push segment's saved start to the skill's first step, `rollout.advance_logged`),
   and the skill's policy run from there (evaluate's per-skill rollout, `rollout.rollout`).

Measured at each skill's first step in C and D (and, for the skill's run, where it ended and
its extremes): the base's pose, forward speed and turn rate; the door angle against the pass
angle and the push's target (pass + push_past_rad); the arm's joints; the gripper opening; the
fingertips in base_link's frame (forward, left minus `push_min_left`, height from push height);
the fingertips against the let-go line (tips y - (free edge y - TIP_CLEAR_M): > 0 not let go);
the motor levels in force m (speed, turn) and the policy's first action; the share of steps off
the fit's support.

`--put-back SKILL:QUANTITY` (repeatable) runs the chain again with, where SKILL takes over, one
quantity of the chained state put back to D's value at SKILL's first step: `arm` (the three
arm joints and the wrist, positions, velocities zeroed), `base` (the base's pose and its
velocity), `door` (the hinge angle and rate).
If that quantity is why SKILL fails chained, SKILL then succeeds; if it still fails, it is not.

`--let-go-clear X` judges push.let_go, in the chain and from D, by the push's goal with the
fingertips X m below the open panel's free edge instead of the robot's TIP_CLEAR_M (0.02): does
the next skill (the learned traverse) go through from where the let-go gets to? (the traverse's
outcome is printed per start).

`--arm-hold` holds the arm joints a skill's motor program does not command with the
demonstrator's arm PID at where they were at the skill's first step (the package holds them with
zero velocity): a patch of the Spangle actuator inside this script only, to test whether the
arm's sag under the door during the policy's push is what the let-go cannot start from.

Writes one row per (start, run, skill) with --out and prints the tables.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import numpy as np
import polars as pl

from sas_pipe.artifacts.goaltests import goal_tests_path, read_goal_tests
from sas_pipe.artifacts.selection import compared, load_fits, load_phase_level, load_selection
from sas_pipe.closedloop.chain import run_chain
from sas_pipe.closedloop.demotrack import read_track
from sas_pipe.closedloop.goaltests import GoalSpec
from sas_pipe.closedloop.phases import skill_start
from sas_pipe.closedloop.rollout import advance_logged, leaves_support, rollout
from sas_pipe.closedloop.startstate import read_demo_log, restore_segment_start
from sas_pipe.robot.spangle import task

WATCH = ("push.push", "push.let_go")
FIRST = "grasp.reach"
LAST = "traverse.clear+drive"
QUANTITIES = ("arm", "base", "door")


def measure(ep) -> dict:
    """The state's quantities the module docstring lists (the true state)."""
    robot, world = ep.robot, ep.world
    lay = world.layout
    pos, yaw = robot.base_pose()
    lin, ang = ep.p.getBaseVelocity(robot.body)
    tips = task.fingertip_point(robot)
    f, left, z = task.in_base_frame(robot, tips)
    angle = world.door_angle()
    target = task.pass_angle(lay) + ep.cfg.push_past_rad
    return {"x": float(pos[0]), "y": float(pos[1]), "yaw": float(yaw),
            "speed": float(lin[0] * math.cos(yaw) + lin[1] * math.sin(yaw)),
            "turn": float(ang[2]), "door": float(angle),
            "door_vs_pass": float(angle - task.pass_angle(lay)),
            "door_vs_target": float(angle - target),
            "arm": [float(v) for v in robot.arm_positions()],
            "opening": float(robot.gripper_opening()),
            "tip_fwd": float(f), "tip_left": float(left) - task.push_min_left(lay),
            "tip_h": float(z) + task.BASE_HEIGHT_M - task.PUSH_HEIGHT_M,
            "tip_above_letgo": float(tips[1]) - (task.free_edge_y(lay, angle) - task.TIP_CLEAR_M),
            "door_touch": bool(ep.p.getContactPoints(robot.body, world.door))}


def levels(phi: dict) -> tuple[float, float]:
    """The navigation levels in force (speed, turn) in a step's online features."""
    return (float(phi.get("m.navigation.speed") or 0.0),
            float(phi.get("m.navigation.turn") or 0.0))


def demonstrator_state(log, track, skill, level):
    """(the Episode at the demonstrator's first step of `skill`, that step): the log's commands
    run from its segment's saved start (the caller closes it)."""
    start = skill_start(log, level.members(skill))
    ep = restore_segment_start(log, start.segment)
    advance_logged(ep, track, log.spans[start.segment].first_step, start.first_step)
    return ep, start


def joint_and_vel(ep, names):
    robot = ep.robot
    return [(robot.joint[n], *ep.p.getJointState(robot.body, robot.joint[n])[:2]) for n in names]


def put_back(ep, d_ep, quantity: str) -> None:
    """Set `quantity` of the chained state `ep` to the demonstrator's `d_ep` (module docstring)."""
    from sas_pipe.robot.spangle.robot import ARM_DOF

    p, robot = ep.p, ep.robot
    if quantity == "arm":
        for (j, q, _), _ in zip(joint_and_vel(d_ep, ARM_DOF), ARM_DOF):
            p.resetJointState(robot.body, j, q, 0.0)
    elif quantity == "base":
        pos, orn = d_ep.p.getBasePositionAndOrientation(d_ep.robot.body)
        lin, ang = d_ep.p.getBaseVelocity(d_ep.robot.body)
        p.resetBasePositionAndOrientation(robot.body, pos, orn)
        p.resetBaseVelocity(robot.body, lin, ang)
    elif quantity == "door":
        q, dq = d_ep.p.getJointState(d_ep.world.door, d_ep.world.hinge_joint)[:2]
        p.resetJointState(ep.world.door, ep.world.hinge_joint, q, dq)
    else:
        raise ValueError(f"unknown quantity {quantity!r} (known: {', '.join(QUANTITIES)})")


class LetGoClear:
    """The push's goal test with the fingertips `clear` m below the open panel's free edge (the
    robot's: TIP_CLEAR_M), the door at the pass angle: a GoalSpec-like `test(robot)`."""

    def __init__(self, clear: float):
        self.clear = clear

    def test(self, robot):
        return self

    def reached(self, ep) -> bool:
        lay, angle = ep.world.layout, ep.world.door_angle()
        tips_y = float(task.fingertip_point(ep.robot)[1])
        return angle >= task.pass_angle(lay) and tips_y < task.free_edge_y(lay, angle) - self.clear

    def residual(self, ep) -> float:
        return 0.0 if self.reached(ep) else 1.0


def patch_arm_hold() -> None:
    """--arm-hold: the Spangle actuator's uncommanded arm joints held by the demonstrator's PID
    at the skill's first step's positions (this script's process only)."""
    from sas_pipe.robot.spangle import actuate
    from sas_pipe.robot.spangle.demonstrator import ARM_RATE, ArmPID

    drive = actuate.Actuator.drive

    def held_drive(self, levels, ep):
        cmd = drive(self, levels, ep)
        free = [i for i in range(4) if ("arm", i) not in actuate.TARGETS[self.motor]]
        if free:
            q = ep.robot.arm_positions()
            if getattr(self, "_hold_q", None) is None:
                self._hold_q, self._hold_pid = q.copy(), ArmPID(1.0 / ep.cfg.control_rate_hz)
            u = self._hold_pid(self._hold_q, q, ARM_RATE["hold"])
            for i in free:
                cmd.arm_rad_s[i] = u[i]
        return cmd

    actuate.Actuator.drive = held_drive


def chosen_fits(run_dir: Path, skills: list[str]) -> list[tuple[str, object]]:
    """(skill, the chosen space's fit) of each skill, from the selection's files."""
    selection, fits = load_selection(run_dir), load_fits(run_dir)
    out = []
    for skill in skills:
        picked = compared(selection, skill, ("chosen",))
        if not picked:
            sys.exit(f"error: the selection has no chosen space for {skill}")
        out.append((skill, fits[(skill, picked[0][1])]))
    return out


def derived_goals(run_dir: Path) -> dict[str, GoalSpec]:
    """The derived goal tests evaluate stored (RUN/evaluate/goal_tests.json: run `sas-pipe
    evaluate RUN --goal-test derived` once first)."""
    stored = read_goal_tests(goal_tests_path(run_dir))
    if stored is None:
        sys.exit(f"error: no {goal_tests_path(run_dir)}: run sas-pipe evaluate RUN --goal-test "
                 "derived first")
    return {s: GoalSpec.from_dict(d) for s, d in stored["skills"].items()}


def run(run_dir: Path, log_path: str, rule: str, horizon: float, put: list[tuple[str, str]],
        clear: float | None = None):
    level = load_phase_level(run_dir)
    names = list(level.names)
    skills = chosen_fits(run_dir, names[names.index(FIRST):names.index(LAST) + 1])
    fits = dict(skills)
    topics = None      # the robot's own topics: the run's tables were featurized with them
    specs = derived_goals(run_dir) if rule == "derived" else {}
    last = {level.segment(n): n for n in level.names}
    specs = {last[s]: spec for s, spec in specs.items() if s in last}
    goals = {s: specs[s] for s, _ in skills if s in specs}
    if clear is not None:
        goals["push.let_go"] = LetGoClear(clear)
    log = read_demo_log(log_path)
    n = max(sp.last_step for sp in log.spans.values()) + 1
    track = read_track(log.path, log.record_config().control_rate_hz, n, log.robot)
    robot = log.robot
    rows = []

    # D: the demonstrator's own starts and the per-skill rollouts from them
    d_state, d_levels = {}, {}
    for skill in WATCH:
        ep, start = demonstrator_state(log, track, skill, level)
        try:
            d_state[skill] = measure(ep)
        finally:
            ep.close()
        fit = fits[skill]
        spec = goals.get(skill)
        goal = spec.test(robot) if spec is not None else robot.goal(level.last_phase(skill))
        trace = []
        res = rollout(log, track, start.segment, fit, horizon_factor=horizon, topics=topics,
                      goal=goal, start_step=start.first_step, n_steps=start.n_steps,
                      observer=lambda i, e, t=trace: t.append(measure(e)))
        for t, phi in zip(trace, res.features):
            t["m"] = levels(phi)
        phi0 = res.features[0] if res.features else {}
        d_levels[skill] = {c: phi0.get(c) for c in ("m.navigation.speed", "m.navigation.turn")}
        rows.append(row(log, "D", skill, d_state[skill], trace, res.success, res.steps,
                        res.max_steps, res.residual, res.off_support_frac, phi0, fit))

    runs = [("C", None)] + [(f"C+{s}:{q}", (s, q)) for s, q in put]
    for name, swap in runs:
        traces: dict[int, list] = {}
        firsts: dict[int, dict] = {}
        offs: dict[int, list] = {}

        def observer(k, step, ep, phi, swap=swap, traces=traces, firsts=firsts, offs=offs):
            skill = skills[k][0]
            if phi is None:          # skill k ended: the next one's start
                if swap is not None and k + 1 < len(skills) and skills[k + 1][0] == swap[0]:
                    d_ep, _ = demonstrator_state(log, track, swap[0], level)
                    try:
                        put_back(ep, d_ep, swap[1])
                    finally:
                        d_ep.close()
                if skill in WATCH:
                    traces.setdefault(k, []).append(measure(ep))
                return
            if skill in WATCH:
                traces.setdefault(k, []).append({**measure(ep), "m": levels(phi)})
                firsts.setdefault(k, phi)
                offs.setdefault(k, []).append(leaves_support(skills[k][1], phi))

        outcomes = run_chain(log, track, skills, horizon_factor=horizon, topics=topics,
                             goals=goals, level=level, observer=observer)
        print(log.demo_id, name, "traverse:", outcomes[-1].end_reason, flush=True)
        for k, o in enumerate(outcomes):
            if o.segment not in WATCH or o.start_step is None:
                continue
            rows.append(row(log, name, o.segment, traces[k][0], traces[k], o.reached,
                            o.end_step - o.start_step, o.max_steps, o.residual,
                            o.off_support_frac, firsts.get(k, {}), fits[o.segment]))
    return rows


def row(log, run_name, skill, start, trace, success, steps, max_steps, residual, off, phi0,
        fit) -> dict:
    end = trace[-1]
    x = np.array([[np.nan if phi0.get(c) is None else phi0[c] for c in fit.pi_basis.columns]])
    a0 = (fit.pi_basis.dense(x) @ fit.w_policy)[0] if phi0 else [np.nan, np.nan]
    return {"demo_id": log.demo_id, "run": run_name, "skill": skill, "success": bool(success),
            "steps": int(steps), "max_steps": int(max_steps), "residual": float(residual),
            "off_support": float(off),
            **{f"start_{k}": v for k, v in start.items() if k != "arm"},
            **{f"start_q{i}": v for i, v in enumerate(start["arm"])},
            "start_m_speed": phi0.get("m.navigation.speed"),
            "start_m_turn": phi0.get("m.navigation.turn"),
            "a0_speed": float(a0[0]), "a0_turn": float(a0[1]),
            "max_door_vs_target": max(t["door_vs_target"] for t in trace),
            "end_door_vs_target": end["door_vs_target"],
            "end_tip_above_letgo": end["tip_above_letgo"], "end_speed": end["speed"],
            "end_turn": end["turn"], "end_yaw": end["yaw"],
            "min_tip_above_letgo": min(t["tip_above_letgo"] for t in trace),
            "end_tip_fwd": end["tip_fwd"], "end_tip_left": end["tip_left"],
            "end_tip_h": end["tip_h"], **{f"end_q{i}": v for i, v in enumerate(end["arm"])},
            "trace": trace,
            "phi0": {c: phi0.get(c) for c in fit.state_columns}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("logs", nargs="+")
    ap.add_argument("--goal-test", default="demonstrator", choices=("demonstrator", "derived"))
    ap.add_argument("--horizon", type=float, default=1.5)
    ap.add_argument("--put-back", action="append", default=[], metavar="SKILL:QUANTITY")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--let-go-clear", type=float, metavar="X",
                    help="push.let_go's goal: the fingertips X m below the free edge")
    ap.add_argument("--arm-hold", action="store_true",
                    help="hold uncommanded arm joints with the demonstrator's PID (a patch)")
    ap.add_argument("--trace", action="store_true",
                    help="print push.let_go's every step: yaw/turn rate/turn level in force/tips "
                    "above the let-go line (mm)")
    args = ap.parse_args()
    put = [tuple(s.split(":", 1)) for s in args.put_back]
    if args.arm_hold:
        patch_arm_hold()
    rows = []
    for path in args.logs:
        rows.extend(run(args.run, path, args.goal_test, args.horizon, put, args.let_go_clear))
    df = pl.DataFrame([{k: v for k, v in r.items() if k not in ("phi0", "trace")}
                       for r in rows])
    if args.out:
        pl.DataFrame([{**{k: v for k, v in r.items() if k not in ("phi0", "trace")},
                       "phi0": str(r["phi0"]), "trace": str(r["trace"])}
                      for r in rows]).write_parquet(args.out)
    pl.Config.set_tbl_rows(500)
    pl.Config.set_tbl_cols(40)
    pl.Config.set_tbl_width_chars(400)
    pl.Config.set_float_precision(4)
    for skill in WATCH:
        sub = df.filter(pl.col("skill") == skill).sort("demo_id", "run")
        print(f"\n== {skill}")
        print(sub.select("demo_id", "run", "success", "steps", "max_steps", "residual",
                         "off_support", "start_door_vs_target", "start_speed", "start_turn",
                         "start_tip_fwd", "start_tip_left", "start_tip_h",
                         "start_tip_above_letgo", "start_m_speed", "start_m_turn", "a0_speed",
                         "a0_turn", "max_door_vs_target", "end_door_vs_target",
                         "end_tip_above_letgo", "min_tip_above_letgo"))
        print(sub.group_by("run").agg(pl.col("success").sum(), pl.len()).sort("run"))
    for r in rows:
        if r["skill"] == "push.let_go":
            print(r["demo_id"], r["run"], {k: None if v is None else round(v, 4)
                                           for k, v in r["phi0"].items()})
            if args.trace:   # per step: yaw, turn rate, tips above the let-go line, door
                print("   ", " ".join(f"{t['yaw']:+.3f}/{t['turn']:+.2f}/"
                                      f"{t.get('m', (0, math.nan))[1]:+.2f}/"
                                      f"{1000 * t['tip_above_letgo']:+.1f}"
                                      for t in r["trace"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Is there a linear policy in the grasp's chosen space that grasps, or is the policy class the
limit? DAgger (Ross, Gordon and Bagnell, AISTATS 2011), the demonstrator (or a state-based copy
of its controller) as the expert.

    python studies/grasp_dagger/run.py RUN_DIR [--space chosen] [--iterations 4]
        [--train 20] [--heldout 10] [--workers 2]
        [--policy-basis fitted|rbf|quadratic] [--ridge-rel 1e-3]
        [--expert demonstrator|state] [--expert-alone] [--truth KIND] [--beta B]
        [--steer-to expert|zero]

refine's learner (PoWER) never finds a grasp policy that succeeds from more than one of its three
starts, and the fit on the demonstrations succeeds from 2 of 10 held-out starts. Both could be
the search's fault, not the policy class's: the fit only sees states the demonstrator visited,
and once the policy drifts off them it meets states no demonstration labels. DAgger asks the
class directly. Each iteration runs the current policy from the training demonstrations' grasp
starts (RUN/logs), with the demonstrator beside it as a shadow (studies/oracle_state/run.py's
`grasp_command`: its controller state restored from the log, `Demonstrator.step` on the true
state, nothing it computes sent), labels every visited state with the action that would have
given the demonstrator's command (a = its command - m, the fit's increment), adds these rows to
the demonstrations' rows, and refits the policy by ridge least squares in the space's own policy
basis (uniform weights, select's default; the ridge select chose for it, `policy_ridge_abs`).
Every iteration's policy is also run from the held-out starts (RUN/evaluate/logs), which the
learner never runs.

`--policy-basis rbf` fits the policy in the value's RBF basis instead (the paper's: the same
functions as the value), `quadratic` in select's quadratic basis over the same columns, each
with ridge `--ridge-rel` x the mean diagonal of the demonstrations' Psi'Psi (select's relative
rule; one value, not select's held-out choice).

`--truth KIND` runs on studies/oracle_state/run.py's output directory for that truth (its
spaces `Oracle` and `Oracle+<chosen>` read the demonstrator's own quantities as sensor columns;
link its evaluate/logs to the run's). That is the control: with `grasp_pid_raw` and select's
quadratic policy basis the fit already grasps from 10 of 10 held-out starts, so DAgger must
keep it there; if it does not, the procedure, not the class, is what fails.

`--expert state` labels the visited states with `state_expert` instead: the demonstrator's
controller with its phase read from the state (how close the grasp point is to the hub and to
the line from the pre-grasp point to it), not from its history, and its PID's proportional part
only. The demonstrator's own labels depend on whether it has been at the pre-grasp point, which
no state shows; these do not. `--expert-alone` runs that expert itself from every start, the
check that it grasps.

`--beta B` is DAgger's mixture (Ross et al.'s pi_i = beta_i pi* + (1 - beta_i) pi_hat_i): the
training rollouts of iteration i send the expert's action instead of the policy's at each step
with probability B^(i+1) (the demonstrations are the expert's own iteration, beta 1), so the
labelled states reach the phases the policy alone never reaches. `--steer-to zero` is its
control: a mixed step sets the levels to zero (a = -m) instead of sending the expert's action.
The held-out rollouts always run the policy alone; printed for them: the grasp point's closest
approach to the pre-grasp point and to the hub's grasp point (medians).

Iteration 0 is the fit on the demonstrations alone, refitted here. It must reproduce select's
fit with `fitted` (printed: the largest weight difference, relative). If some iteration's policy
succeeds from most held-out starts, a policy of this class in this space can grasp, and
refine's failure is the search's. If none does, the class does not follow that expert on its
own states; that is not a proof that no policy of the class grasps (DAgger fits the expert's
labels, not the task's success). Printed per iteration, so a reader can tell which phase the
labels came from: the expert's phase at the training rollouts' states, the closest approach to
the pre-grasp point and the widest gripper opening (medians over the starts).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import importlib.util
import os
import sys
import time
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder
# One thread per library, set before numpy, polars or the simulator load.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "POLARS_MAX_THREADS",
             "RAYON_NUM_THREADS"):
    os.environ[_var] = "1"

SEGMENT = "grasp"


@functools.cache

def load_start_log(path: str | Path):
    """A log's saved start states and its demonstrated track, as evaluate reads them."""
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.startstate import read_demo_log

    log = read_demo_log(path)
    n = max(s.last_step for s in log.spans.values()) + 1
    return log, read_track(log.path, log.record_config().control_rate_hz, n)

def _oracle():
    """studies/oracle_state/run.py, loaded once per process (its shadow demonstrator, truths
    and oracle program)."""
    path = Path(__file__).resolve().parents[1] / "oracle_state" / "run.py"
    spec = importlib.util.spec_from_file_location("oracle_state", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class _Shadow:
    """The demonstrator beside a rollout (studies/oracle_state/run.py's `shadow_step`, once per
    visited state): per step i, the command it would send (4 joint velocities and its gripper
    set-point) and, for a run whose spaces read the oracle columns (`--truth`), their value."""

    def __init__(self, log, kind: str | None):
        self.log, self.kind, self.values, self.commands = log, kind, {}, {}
        self.phases: dict[int, str] = {}
        self.step = _oracle().shadow_step

    def observe(self, i, ep) -> None:
        self.phases[i] = ep.demo.phase if i else self.log.states[SEGMENT][1]["demonstrator"][
            "phase"]                     # the phase it labels state i in
        got = self.step(ep, self.log.states[SEGMENT][1]["demonstrator"], i)
        self.commands[i] = got["grasp_command"]
        if self.kind is not None:
            self.values[i] = got[self.kind]


def state_expert(ep) -> tuple[list[float], str]:
    """A grasp expert whose command is a function of the state alone (`--expert state`): the
    demonstrator's set-points, rates, gains and velocity scaling, with its phase read from the
    state instead of its history.
    - close (the hub's grasp point within ARRIVED_M["hub"] and the beam broken): shut the
      fingers, hold the hub's set-point;
    - insert (within ARRIVED_M["pregrasp"] of the line from the pre-grasp point to the hub, not
      behind the pre-grasp point by more than that, fingers open to within 5 mm): the hub;
    - reach (anything else): the pre-grasp point, fingers open.
    Its arm command is the PID's proportional part only (the integral and derivative are
    history too), scaled to the velocity limits as `ArmPID` scales it. Returns the 4 joint
    velocities and the gripper set-point (as `shadow_step`'s grasp_command), and the phase."""
    import numpy as np

    from sas_pipe.robot.spangle import task
    from sas_pipe.robot.spangle.demonstrator import (
        ARM_RATE,
        ARRIVED_M,
        GRASP_DEPTH_M,
        GRIPPER_OPEN_M,
        GRIPPER_OPENING_LIMITS_M,
        KP,
        PREGRASP_BACK_M,
        clip_arm,
    )
    d, robot, world = ep.demo, ep.robot, ep.world
    hub = world.handle_grasp_point(GRASP_DEPTH_M)
    pre = world.handle_grasp_point(GRASP_DEPTH_M + PREGRASP_BACK_M)
    gp = task.grasp_point(robot)
    axis = (hub - pre) / np.linalg.norm(hub - pre)
    along = float((gp - pre) @ axis)
    lateral = float(np.linalg.norm(gp - pre - along * axis))
    opening = robot.gripper_opening()
    if np.linalg.norm(gp - hub) < ARRIVED_M["hub"] and d.sensors.beam():
        phase, point, rate, grip = "close", hub, ARM_RATE["insert"], GRIPPER_OPENING_LIMITS_M[0]
    elif (lateral < ARRIVED_M["pregrasp"] and along > -ARRIVED_M["pregrasp"]
          and opening > GRIPPER_OPEN_M - 0.005):
        phase, point, rate, grip = "insert", hub, ARM_RATE["insert"], GRIPPER_OPEN_M
    else:
        phase, point, rate, grip = "reach", pre, ARM_RATE["reach"], GRIPPER_OPEN_M
    u = KP * (clip_arm(d.ik(point, 0.0)) - robot.arm_positions())
    over = float(np.max(np.abs(u) / (rate * d.pid.limits)))
    return list(u / over if over > 1.0 else u) + [grip], phase


def expert_alone(log_path: str) -> tuple[str, bool, int]:
    """The state expert run closed loop from the log's grasp start (its own commands sent), to
    the grasp's goal test or 1.5 x the demonstrated steps: (demo_id, success, steps)."""
    import math

    from sas_pipe.closedloop.startstate import restore_segment_start
    from sas_pipe.robot.spangle.goals import GoalTest
    from sas_pipe.robot.spangle.robot import gripper_rate

    log, _ = load_start_log(log_path)
    span = log.spans[SEGMENT]
    goal = GoalTest(SEGMENT)
    ep = restore_segment_start(log, SEGMENT)
    try:
        for i in range(math.ceil(1.5 * span.n_steps)):
            if goal.reached(ep):
                return log.demo_id, True, i + 1
            cmd, _ = state_expert(ep)
            ep.robot.command_base(0.0, 0.0)
            ep.robot.command_arm(cmd[:4], gripper_rate(cmd[4], ep.robot.gripper_opening()))
            ep.physics(ep.cfg.substeps)
        return log.demo_id, False, math.ceil(1.5 * span.n_steps)
    finally:
        ep.close()


def expert_rollout(args) -> tuple:
    """One rollout of `fit` from the log's grasp start with the shadow demonstrator:
    (demo_id, success, residual, X (visited states, the policy basis' columns), A* (the
    demonstrator's increments there, a = its command - m), the expert's phase at each of
    them, and [closest approach to the pre-grasp point, widest gripper opening, closest
    approach to the hub's grasp point (m), share of the steps the expert's action was sent]);
    label=False leaves A* and the phases empty and sends the policy's actions only. With beta
    > 0 a labelled rollout sends, at each step with probability beta, the expert's action
    (steer_to "expert") or levels of zero ("zero") instead of the policy's."""
    import numpy as np

    log_path, fit, label, kind, expert, beta, seed, steer_to = args
    from sas_pipe.closedloop.rollout import rollout
    from sas_pipe.robot.spangle import task
    from sas_pipe.robot.spangle.actuate import Actuator
    from sas_pipe.robot.spangle.demonstrator import GRASP_DEPTH_M, PREGRASP_BACK_M

    log, track = load_start_log(log_path)
    shadow = _Shadow(log, kind)
    if kind is not None:     # the oracle program reads the shadow's values (registered once)
        oracle = _oracle_registered(kind)
        oracle._Truth.fn = lambda ep, ctx, i: shadow.values[i]

    closest = [np.inf, 0.0, np.inf]  # the grasp point's closest approach to the pre-grasp
                                     # point, the gripper's widest opening (the expert's reach
                                     # ends within ARRIVED_M["pregrasp"] at > GRIPPER_OPEN_M -
                                     # 5 mm), and its closest approach to the hub's grasp point

    def observer(i, ep):
        pre = ep.world.handle_grasp_point(GRASP_DEPTH_M + PREGRASP_BACK_M)
        gp = task.grasp_point(ep.robot)
        closest[0] = min(closest[0], float(np.linalg.norm(gp - pre)))
        closest[1] = max(closest[1], float(ep.robot.gripper_opening()))
        closest[2] = min(closest[2], float(np.linalg.norm(
            gp - ep.world.handle_grasp_point(GRASP_DEPTH_M))))
        if kind is not None or (label and expert == "demonstrator"):
            shadow.observe(i, ep)          # the demonstrator's labels, and the oracle's values
        if label and expert == "state":
            shadow.commands[i], shadow.phases[i] = state_expert(ep)
        if kind is not None:
            oracle._Truth.ep, oracle._Truth.i = ep, i
    # the beta mixture (Ross et al.'s pi_i = beta pi* + (1 - beta) pi_hat): at each step, with
    # probability beta, the expert's action is sent instead of the policy's (labelled rollouts
    # only; a draw per step, seeded by the start and the iteration)
    coin = np.random.default_rng([seed, int(log.demo_id.rsplit("-", 1)[-1])])
    steered = [0]

    def steer(i, m, a):
        if coin.random() >= beta:
            return a
        steered[0] += 1
        if steer_to == "zero":        # the control: stop the levels instead (a = -m)
            return -m
        return np.array(program_levels(fit.motor, shadow.commands[i])) - m
    res = rollout(log, track, SEGMENT, fit, horizon_factor=1.5, observer=observer,
                  steer=steer if label and beta > 0.0 else None)
    cols = list(fit.pi_basis.columns)
    n = len(res.features)
    X = np.array([[np.nan if f[c] is None else f[c] for c in cols] for f in res.features]
                 ).reshape(n, len(cols))
    A = np.zeros((0, len(fit.motor_columns)))
    if label:
        levels = Actuator(fit.motor, fit.motor_columns).level_columns
        m = np.array([[f[c] for c in levels] for f in res.features]).reshape(n, len(levels))
        A = np.array([program_levels(fit.motor, shadow.commands[i]) for i in range(n)]
                     ).reshape(n, -1) - m
    phases = [shadow.phases[i] for i in range(n)] if label else []
    return (log.demo_id, bool(res.success), float(res.residual), X, A, phases,
            closest + [steered[0] / max(n, 1)])


def program_levels(motor: str, command: list[float]) -> list[float]:
    """The demonstrator's grasp command (4 joint velocities, gripper set-point) as motor
    program `motor`'s levels (evaluate's TARGETS order). The grasp's demonstrator stands the
    base still, so a base level is 0."""
    from sas_pipe.robot.spangle.actuate import TARGETS
    return [0.0 if kind == "base" else command[4] if kind == "gripper" else command[i]
            for kind, i in TARGETS[motor]]


def _oracle_registered(kind: str):
    """studies/oracle_state/run.py, its program registered in this process (once), reading the
    columns of truth `kind`."""
    from sas_pipe.programs.registry import SENSORS
    mod = _oracle()
    if mod.OracleSensor.name not in SENSORS:
        SENSORS.register(mod.OracleSensor)
    mod._Truth.ranges = mod.TRUTHS[kind][1]
    return mod


def demonstration_rows(run: Path, fit) -> tuple:
    """The training tables' grasp rows: the policy basis' columns and the fit's actions."""
    import numpy as np
    import polars as pl

    from sas_pipe.artifacts.features import feature_tables
    cols, acts = list(fit.pi_basis.columns), list(fit.motor_columns)
    X, A = [], []
    for path in feature_tables(run):
        df = pl.read_parquet(path, columns=["segment", *cols, *acts]).filter(
            pl.col("segment") == SEGMENT)
        X.append(df.select(cols).cast(pl.Float64).to_numpy())
        A.append(df.select(acts).cast(pl.Float64).to_numpy())
    return np.vstack(X), np.vstack(A)


def other_basis(run: Path, fit, kind: str):
    """The value's RBF basis, or select's quadratic basis over the policy's columns (ranges
    from the first table's declared ranges)."""
    import json

    import polars as pl

    from sas_pipe.artifacts.features import feature_tables
    from sas_pipe.model.basis import Basis
    if kind == "rbf":
        return fit.basis
    ranges = json.loads(pl.read_parquet_metadata(feature_tables(run)[0])["sas_pipe.ranges"])
    return Basis.quadratic(fit.pi_basis.columns, ranges)


def ridge_fit(basis, X, A, ridge_abs: float):
    """argmin_W ||Psi W - A||^2 + ridge_abs ||W||^2, Psi = basis.dense(X)."""
    import numpy as np

    Psi = basis.dense(X)
    G = Psi.T @ Psi + ridge_abs * np.eye(Psi.shape[1])
    return np.linalg.solve(G, Psi.T @ A)


def main() -> None:
    import multiprocessing as mp
    from collections import Counter

    import numpy as np
    import polars as pl

    from sas_pipe.artifacts.selection import compared, load_fits, load_selection

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--space", default="chosen")
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--train", type=int, default=20, help="training starts (RUN/logs)")
    ap.add_argument("--heldout", type=int, default=10, help="held-out starts (RUN/evaluate/logs)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--policy-basis", default="fitted", choices=("fitted", "rbf", "quadratic"))
    ap.add_argument("--truth", default=None, choices=("grasp_command", "grasp_pid_raw",
                                                     "grasp_target", "grasp_hub_ik"),
                    help="RUN_DIR is studies/oracle_state/run.py's output for this truth: its "
                         "spaces read the s.oracle.pose.* columns (the control: a space whose "
                         "fit is known to grasp)")
    ap.add_argument("--expert", default="demonstrator", choices=("demonstrator", "state"),
                    help="who labels the visited states: the recorded demonstrator (its phase is "
                         "history) or state_expert (the same controller, its phase read from "
                         "the state)")
    ap.add_argument("--expert-alone", action="store_true",
                    help="only run state_expert itself from the training and held-out starts")
    ap.add_argument("--beta", type=float, default=0.0,
                    help="DAgger's mixture: iteration i's training rollouts send the expert's "
                         "action instead of the policy's at each step with probability "
                         "beta^(i+1) (the demonstrations being the pure expert's iteration); "
                         "0, the default, runs the policy alone")
    ap.add_argument("--steer-to", default="expert", choices=("expert", "zero"),
                    help="what a mixed step sends: the expert's action, or (the control) "
                         "levels of zero, a = -m")
    ap.add_argument("--ridge-rel", type=float, default=1e-3,
                    help="relative ridge for --policy-basis rbf or quadratic")
    args = ap.parse_args()
    run = args.run_dir.resolve()
    if args.expert_alone:
        for d in (run / "logs", run / "evaluate" / "logs"):
            logs = [str(p) for p in sorted(d.glob("*.mcap"))]
            if not logs:
                raise SystemExit(f"error: no .mcap logs in {d}")
            with mp.get_context("spawn").Pool(args.workers) as pool:
                res = pool.map(expert_alone, logs)
            print(f"state_expert from {d}: {sum(r[1] for r in res)}/{len(res)} "
                  f"(steps {min(r[2] for r in res)}-{max(r[2] for r in res)})", flush=True)
        return
    sel = load_selection(run)
    spaces = compared(sel, SEGMENT, (args.space,))
    if not spaces:
        raise SystemExit(f"error: --space {args.space}: not an eligible {SEGMENT} space of {run}")
    _, name, _ = spaces[0]
    fit = load_fits(run)[(SEGMENT, name)]
    row = sel.filter((pl.col("segment") == SEGMENT) & (pl.col("abstraction") == name))
    ridge_abs = float(row["policy_ridge_abs"][0])
    train = [str(p) for p in sorted((run / "logs").glob("*.mcap"))[:args.train]]
    held = [str(p) for p in sorted((run / "evaluate" / "logs").glob("*.mcap"))[:args.heldout]]
    if not train or not held:
        raise SystemExit(f"error: {run} needs logs/ and evaluate/logs/ with .mcap files")

    if args.policy_basis != "fitted":
        fit = dataclasses.replace(fit, policy_basis=other_basis(run, fit, args.policy_basis))
    X, A = demonstration_rows(run, fit)
    if args.policy_basis != "fitted":
        Psi = fit.pi_basis.dense(X)
        ridge_abs = args.ridge_rel * float(np.mean(np.einsum("ij,ij->j", Psi, Psi)))
    W = ridge_fit(fit.pi_basis, X, A, ridge_abs)
    check = (f"; refit vs select's fit: max |dW| / max |W| = "
             f"{np.abs(W - fit.w_policy).max() / np.abs(fit.w_policy).max():.2e}"
             if args.policy_basis == "fitted" else "")
    print(f"{SEGMENT} {name}: {len(X)} demonstrated rows, policy basis {fit.pi_basis.kind} "
          f"{fit.pi_basis.n_basis} functions x {A.shape[1]} actions, ridge {ridge_abs:.3g}"
          + check, flush=True)
    t0 = time.monotonic()
    with mp.get_context("spawn").Pool(args.workers) as pool:
        for it in range(args.iterations + 1):
            pol = dataclasses.replace(fit, w_policy=W)
            held_res = pool.map(expert_rollout, [(p, pol, False, args.truth, args.expert,
                                                  0.0, 0, "expert") for p in held])
            wins = sum(r[1] for r in held_res)
            line = (f"iteration {it}: {len(X)} rows; held-out {wins}/{len(held)} "
                    f"(residuals {' '.join(f'{r[2]:.3f}' for r in held_res)}; closest to the "
                    f"pre-grasp point {np.median([r[6][0] for r in held_res]) * 1000:.1f} mm, "
                    f"to the hub {np.median([r[6][2] for r in held_res]) * 1000:.1f} mm)")
            if it == args.iterations:
                print(line + f"  [{time.monotonic() - t0:.0f} s]", flush=True)
                break
            beta = args.beta ** (it + 1) if args.beta > 0.0 else 0.0
            train_res = pool.map(expert_rollout, [(p, pol, True, args.truth, args.expert,
                                                   beta, it, args.steer_to) for p in train])
            tw = sum(r[1] for r in train_res)
            phases = Counter(p for r in train_res for p in r[5])
            shares = ", ".join(f"{p} {n / sum(phases.values()):.0%}" for p, n in
                               phases.most_common())
            near = np.median([r[6][0] for r in train_res]) * 1000
            wide = np.median([r[6][1] for r in train_res]) * 1000
            sent = "the expert's action" if args.steer_to == "expert" else "zero levels"
            mixed = (f"; beta {beta:.3g}: {sent} sent at "
                     f"{np.mean([r[6][3] for r in train_res]):.0%} of the steps"
                     if beta > 0.0 else "")
            print(line + mixed + f"; training starts {tw}/{len(train)}, the expert's phase at their "
                  f"states: {shares}; closest to the pre-grasp point {near:.1f} mm, widest "
                  f"opening {wide:.1f} mm (medians)  [{time.monotonic() - t0:.0f} s]", flush=True)
            X = np.vstack([X] + [r[3] for r in train_res])
            A = np.vstack([A] + [r[4] for r in train_res])
            W = ridge_fit(fit.pi_basis, X, A, ridge_abs)


if __name__ == "__main__":
    main()

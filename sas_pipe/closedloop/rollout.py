"""One closed-loop rollout of a fitted policy from a segment's saved start state.

Each control step: goal test on the state -> sensors -> the recorder's messages -> the
abstraction programs (`OnlineFeatures`: sensor features and the motor program's level in
force m) -> the fit's basis -> the fitted policy (a, the change of m; or m itself for an
absolute-command fit) -> the new levels, integrated and clipped to the command limits
(`Actuator`) -> the robot's commands, fed back to the motor program as the recorder logs them
-> the recorder's physics step. At most ceil(horizon_factor x the demonstrated length) steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from sas_pipe.artifacts.selection import Fit
from sas_pipe.closedloop.demotrack import DemoTrack
from sas_pipe.closedloop.online import OnlineFeatures, prime
from sas_pipe.closedloop.startstate import DemoLog, restore_segment_start
from sas_pipe.data_files import data_path
from sas_pipe.fsutil import atomic_output
from sas_pipe.logs import LogWriter
from sas_pipe.programs.blob_detect import opencv_single_threaded
from sas_pipe.programs.choose import library_programs
from sas_pipe.programs.library import Library, load_library
from sas_pipe.programs.registry import all_programs
from sas_pipe.programs.step import StepFeaturizer
from sas_pipe.robot.interface import Episode, GoalTest
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS


def sensor_featurizer(columns: list[str] | tuple[str, ...],
                      topics: dict[str, str] | None = None,
                      motor: str | None = None, library: Library | None = None
                      ) -> StepFeaturizer:
    """A StepFeaturizer over the registered sensor programs that produce `columns`, and the
    motor program `motor` (its m columns may be among `columns`), fed by `topics` (role ->
    topic; default the default robot's), with `library`'s program parameters (default the
    packaged library's)."""
    progs = [p for p in (all_programs() if library is None else library_programs(library))
             if (p.kind == "sensor" and any(c in columns for c in p.columns()))
             or (p.kind == "motor" and p.name == motor)]
    fz = StepFeaturizer(progs, topics or dict(ROBOTS[DEFAULT_ROBOT].topics))
    missing = [c for c in columns if c not in fz.columns()]
    if missing:
        raise KeyError(f"no registered program produces {', '.join(missing)}")
    return fz


@dataclass
class RolloutResult:
    """What one rollout did. Arrays have one row per executed control step."""

    success: bool
    steps: int                    # steps until the goal held (or all steps run)
    max_steps: int
    residual: float               # GoalTest.residual at the end
    actions: np.ndarray           # (steps, n_vars) the executed actions (fit.motor_columns:
                                  # the change of the levels after clipping, or the levels)
    features: list[dict]          # the online features of every step
    base_xyz: np.ndarray          # (steps + 1, 3) the state at every step, and the end state
    wrist_xyz: np.ndarray
    log_path: Path | None = None
    # (steps,) bool: the step's state activated a basis function the fit dropped (no training
    # sample reaches it: `leaves_support`); None for the replay, which runs no fit
    off_support: np.ndarray | None = None

    @property
    def off_support_frac(self) -> float:
        """Share of the executed steps whose state was off the fit's support (NaN: none run,
        or no fit)."""
        if self.off_support is None or len(self.off_support) == 0:
            return float("nan")
        return float(np.mean(self.off_support))


def leaves_support(fit: Fit, phi: dict) -> bool:
    """Whether the state of online features `phi` activates (non-zero) a function that the
    fit's value basis, or its policy's own basis, dropped (`Basis.off_support`): the fit has
    no demonstrated sample under that function, so its value and action there are
    extrapolation (the dropped function contributes nothing to either). False for a fit
    without a stored support (every function kept)."""
    bases = [b for b in (fit.basis, fit.policy_basis) if b is not None and b.support is not None]
    for b in bases:
        x = np.array([[np.nan if phi[c] is None else phi[c] for c in b.columns]])
        if b.off_support(x)[0]:
            return True
    return False


def off_support_steps(fit: Fit, features: list[dict]) -> np.ndarray:
    """(len(features),) bool: `leaves_support` of each state, every state of a basis in one
    call (the per-state answers: a row's band does not depend on the other rows)."""
    off = np.zeros(len(features), dtype=bool)
    bases = [b for b in (fit.basis, fit.policy_basis) if b is not None and b.support is not None]
    for b in bases if features else ():
        x = np.array([[np.nan if phi[c] is None else phi[c] for c in b.columns]
                      for phi in features])
        off |= b.off_support(x)
    return off


def rollout(log: DemoLog, track: DemoTrack, segment: str, fit: Fit, *,
            horizon_factor: float = 1.5, save_log: Path | None = None,
            topics: dict[str, str] | None = None,
            observer: Callable[[int, Episode], None] | None = None,
            steer: Callable[[int, np.ndarray, np.ndarray], np.ndarray] | None = None,
            goal: GoalTest | None = None, start_step: int | None = None,
            n_steps: int | None = None) -> RolloutResult:
    """Run `fit`'s policy from the segment's start state of `log` (see module docstring).

    start_step: start later in the segment, at that control step of the log (a skill of the
    phase level): from the segment's saved start the demonstration's logged commands run up to
    it (`advance_logged`), then the policy; n_steps: the demonstrated steps the horizon is
    from (default the segment's).

    topics: featurize's topic config (role -> topic) that the fit's feature tables were made
    with, so the programs read the same topics (the same camera) online; default the log's
    robot's.
    observer: called as observer(i, ep) with every state the rollout visits (i = 0 the
    restored start, before its goal test, ..., and the end state), to measure what the
    result does not keep (studies/closed_loop_diagnosis); it must not change `ep`.
    steer: called as steer(i, m, a) with step i's levels in force m and the policy's action a
    (as the fit computes it: the change of m, or m itself for an absolute fit); what it returns
    is sent instead, through the same Actuator. For benchmarks that mix another controller's
    actions into the policy's (studies/grasp_dagger's beta mixture); None sends a."""
    robot = log.robot
    span = log.spans[segment]
    first = span.first_step if start_step is None else start_step
    if not span.first_step <= first <= span.last_step:
        raise ValueError(f"step {first} is not in segment {segment!r} "
                         f"({span.first_step}-{span.last_step})")
    max_steps = math.ceil(horizon_factor * (span.n_steps if n_steps is None else n_steps))
    fz = sensor_featurizer(fit.state_columns, topics or dict(robot.topics), fit.motor,
                           load_library(data_path(robot.library)))
    actuator = robot.actuator(fit.motor, fit.motor_columns,
                              robot.held_commands(track.commands, first))
    goal = goal or robot.goal(segment)
    ep = restore_segment_start(log, segment)
    try:
        advance_logged(ep, track, span.first_step, first)
        # the rollout's log, if asked for: renamed into place only when complete (the stream
        # is closed before atomic_output renames; an exception discards both)
        with ExitStack() as files:
            # OpenCV on this thread only, as featurize runs the programs: on a 160x120 frame
            # its thread pool costs more CPU than it saves (blob_detect.opencv_single_threaded)
            files.enter_context(opencv_single_threaded())
            online = OnlineFeatures(ep, fz, log.demo_id, all_cameras=save_log is not None,
                                    robot=robot)
            prime(fz, log.path, round(first / ep.cfg.control_rate_hz * 1e9))
            sink = None
            if save_log is not None:
                save_log.parent.mkdir(parents=True, exist_ok=True)
                stream = files.enter_context(
                    files.enter_context(atomic_output(save_log)).open("wb"))
                sink = robot.sink(LogWriter(stream), f"{log.demo_id}/{segment}/{fit.abstraction}",
                                  log.seed, ep.cfg)
            # the levels sent and those in force before them (the actions, made at the end:
            # one array operation, not one a step)
            levels, in_force, feats, base, wrist = [], [], [], [], []
            success, steps = False, max_steps
            policy_basis = fit.pi_basis      # the policy's own basis, if it has one
            cols = list(policy_basis.columns)
            seg_index = robot.skill_index(segment)
            for i in range(max_steps):
                step = first + i
                _track(ep, base, wrist)
                if observer is not None:
                    observer(i, ep)
                if goal.reached(ep):
                    success, steps = True, i + 1
                    break
                data, phi = online.step(step)
                x = np.array([[np.nan if phi[c] is None else phi[c] for c in cols]])
                m = np.array([phi[c] for c in actuator.level_columns])
                a = (policy_basis.dense(x) @ fit.w_policy)[0]
                if steer is not None:
                    a = np.asarray(steer(i, m, a), dtype=float)
                level = actuator.next_levels(m, a)
                cmd = actuator.drive(level, ep)
                ep.send(cmd)
                sent = actuator.logged(seg_index, cmd)
                online.command(data, sent)
                if sink is not None:
                    sink.control_step(ep, replace(data, command=sent))
                levels.append(level)
                in_force.append(m)
                feats.append(phi)
                ep.advance()
            else:
                _track(ep, base, wrist)
                if observer is not None:
                    observer(max_steps, ep)
            residual = goal.residual(ep)
            if sink is not None:
                sink.write_metadata(
                    ep, success=success,
                    failure="" if success else f"goal not reached in {max_steps} steps",
                    segments=[[segment, first, first + len(levels) - 1]],
                    steps=len(levels), abstraction=fit.abstraction)
                sink.log.finish()
    finally:
        ep.close()
    n_vars = len(fit.motor_columns)
    actions = np.array(levels).reshape(-1, n_vars)
    if actuator.increments:   # the change of the levels (row by row the same differences)
        actions = actions - np.array(in_force).reshape(-1, n_vars)
    return RolloutResult(success, steps, max_steps, float(residual),
                         actions, feats, np.array(base),
                         np.array(wrist), save_log, off_support_steps(fit, feats))


def _track(ep: Episode, base: list, wrist: list) -> None:
    """Append the state's tracked points (the robot's `tracked_frames`: base, end effector)."""
    b, w = ep.points()[:2]
    base.append(b)
    wrist.append(w)


def apply_logged_command(ep: Episode, track: DemoTrack, step: int) -> None:
    """Send the demonstration's logged commands of `step`, as the recorder sent them (the
    track's robot's `replay_command`), and advance the simulation one control step."""
    track.robot.replay_command(ep, {topic: msgs[step] for topic, msgs in track.commands.items()})
    ep.advance()


def advance_logged(ep: Episode, track: DemoTrack, first: int, until: int) -> None:
    """Run the demonstration's logged commands of steps first..until-1 (none when until <=
    first): from a segment's restored start, the state the log was in at `until` (the saved
    start of the next segment is reproduced to the last bit, tests/evaluate)."""
    for step in range(first, until):
        apply_logged_command(ep, track, step)


def replay_rollout(log: DemoLog, track: DemoTrack, segment: str, *,
                   until_goal: bool = True, goal: GoalTest | None = None,
                   start_step: int | None = None) -> RolloutResult:
    """The demonstration's own logged commands, open loop from the segment's restored start
    (as the recorder applied them), judged by the same goal test as a policy: the baseline that
    shows the goal is reachable from that start. Runs at most the segment's logged steps; it
    stops when the goal holds, unless until_goal=False (then every logged step runs, and the
    last row of base_xyz / wrist_xyz is the state the logged commands end the segment in).
    start_step: judged from that step of the segment on (a skill of the phase level; the
    steps before it run unjudged and untracked)."""
    span = log.spans[segment]
    first = span.first_step if start_step is None else start_step
    goal = goal or log.robot.goal(segment)
    ep = restore_segment_start(log, segment)
    base, wrist = [], []
    success, steps = False, span.last_step + 1 - first
    try:
        advance_logged(ep, track, span.first_step, first)
        for i, step in enumerate(range(first, span.last_step + 1)):
            _track(ep, base, wrist)
            if not success and goal.reached(ep):
                success, steps = True, i + 1
                if until_goal:
                    break
            apply_logged_command(ep, track, step)
        else:
            _track(ep, base, wrist)
        residual = goal.residual(ep)
    finally:
        ep.close()
    return RolloutResult(success, steps, span.last_step + 1 - first, float(residual),
                         np.zeros((0, 0)), [], np.array(base), np.array(wrist))


def path_distance(executed: np.ndarray, demonstrated: np.ndarray) -> float:
    """Mean over executed points of the distance to the nearest demonstrated point (m)."""
    ex = np.asarray(executed, float)
    de = np.asarray(demonstrated, float)
    de = de[~np.isnan(de).any(axis=1)]
    if len(ex) == 0 or len(de) == 0:
        return float("nan")
    d = np.linalg.norm(ex[:, None, :] - de[None, :, :], axis=2)
    return float(d.min(axis=1).mean())


def action_distance(executed: np.ndarray, demonstrated: np.ndarray, lo: np.ndarray,
                    hi: np.ndarray) -> float:
    """RMS difference of executed and demonstrated actions over their common steps, each
    variable divided by its command range (hi - lo), so 1.0 = a full range apart."""
    n = min(len(executed), len(demonstrated))
    if n == 0:
        return float("nan")
    diff = (np.asarray(executed[:n]) - np.asarray(demonstrated[:n])) / (hi - lo)
    return float(np.sqrt(np.nanmean(diff ** 2)))

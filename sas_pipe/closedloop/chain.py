"""The task chained: the fitted policies of consecutive skills run one after another in one
simulation, from one demonstration's saved start state of the first skill.

One `Episode` is restored at the first skill's start (the approach's, for the whole task); then,
per skill in order, its policy runs closed loop exactly as a single rollout's does
(`closedloop/rollout.py`: goal test on the true state, sensors -> the recorder's messages -> the
programs -> the fit's basis -> the policy -> the Actuator -> one physics step), until the skill's
goal test holds, and the next skill takes over at that step, or until the skill's horizon
(ceil(horizon_factor x the demonstrated length of that skill in this log)), which fails the
episode: the skills after it do not run (with on_horizon "next" the next skill takes over
there instead).

The featurizer carries on across a switch as a robot's would: one StepFeaturizer over the
programs of every skill's space (their sensor programs and motor programs) is fed every step of
the episode, so at a switch the next skill's motor levels in force are the commands the chain
itself sent, the sonar hole's track and the last camera frame are the chain's own; only what
happened before the first skill's start comes from the demonstration's log (`prime`, as a
rollout's does; nothing at the approach's start, step 0). The gripper set-point a skill's motor
program does not command is the one the chain last sent.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from sas_pipe.artifacts.selection import Fit
from sas_pipe.closedloop.demotrack import DemoTrack
from sas_pipe.closedloop.goaltests import GoalSpec
from sas_pipe.closedloop.online import OnlineFeatures, prime
from sas_pipe.closedloop.phases import phase_steps
from sas_pipe.closedloop.rollout import leaves_support
from sas_pipe.closedloop.startstate import DemoLog, restore_segment_start
from sas_pipe.model.phases import PhaseLevel
from sas_pipe.programs.params import Parameters
from sas_pipe.programs.registry import all_programs
from sas_pipe.programs.step import StepFeaturizer
from sas_pipe.robot.interface import Episode, Robot
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS

# why a skill's part of an episode ended
END_GOAL = "goal"          # its goal test held: the next skill took over
END_HORIZON = "horizon"    # its horizon ran out: the episode failed (on_horizon "next": handed on)
END_NOT_RUN = "not_run"    # an earlier skill failed
END_SWITCH = "switch"      # the learned switch handed over to the next skill
END_REASONS = (END_GOAL, END_HORIZON, END_NOT_RUN, END_SWITCH)
# what a skill's horizon running out does: fail the episode, or hand over to the next skill
ON_HORIZON = ("fail", "next")


@dataclass
class SkillOutcome:
    """One skill's part of a chained episode. start_step: the episode's control step it took
    over at; end_step: the step it ended at (its goal held there, so the next skill starts
    there; or its horizon ran out: end_step - start_step = max_steps); None where not run."""

    segment: str
    abstraction: str
    start_step: int | None
    end_step: int | None
    max_steps: int
    reached: bool
    end_reason: str
    residual: float             # GoalTest.residual where it ended (NaN: not run)
    off_support_frac: float     # share of its steps off the fit's support (NaN: none run)


def consecutive(segments: Sequence[str], skills: Sequence[str] | None = None) -> bool:
    """Whether `segments` can be chained: recorded segments (or phases) in the task's order
    (`skills`, the robot's skills or its phases; default the default robot's skills), none
    skipped (each starts where the one before it ended)."""
    skills = list(skills if skills is not None else ROBOTS[DEFAULT_ROBOT].skills)
    if not segments or any(s not in skills for s in segments):
        return False
    idx = [skills.index(s) for s in segments]
    return idx == list(range(idx[0], idx[0] + len(idx)))


def phase_level_of(robot: Robot, names: Sequence[str], level: PhaseLevel | None = None
                   ) -> PhaseLevel | None:
    """The phase level `names` are skills of: `level` (a selection's, model/phases.py), or,
    when every name is one of the robot's phases, each phase its own skill; None: the
    robot's skills (recorded segments)."""
    if level is not None:
        return level
    if names and all(n in robot.phases for n in names):
        return PhaseLevel(tuple((p, (p,), i) for i, p in enumerate(robot.phases)))
    return None


def chain_order(robot: Robot, names: Sequence[str], level: PhaseLevel | None = None
                ) -> tuple[str, ...]:
    """The order `names` are chained in: the robot's skills, or the phase level's skills
    when they are phases (`--segments phases`: each once, in the order the demonstrator first
    runs them; a phase it re-enters is not run again)."""
    level = phase_level_of(robot, names, level)
    return robot.skills if level is None else level.names


def chain_featurizer(fits: Sequence[Fit], topics: dict[str, str] | None = None,
                     parameters: Parameters | None = None) -> StepFeaturizer:
    """One StepFeaturizer over the sensor programs producing any column a fit reads and the
    motor program of every fit: what the robot runs all through the chain."""
    columns = {c for f in fits for c in f.state_columns}
    motors = {f.motor for f in fits}
    progs = [p for p in all_programs(parameters)
             if (p.kind == "sensor" and any(c in columns for c in p.columns()))
             or (p.kind == "motor" and p.name in motors)]
    fz = StepFeaturizer(progs, topics or dict(ROBOTS[DEFAULT_ROBOT].topics))
    missing = sorted(c for c in columns if c not in fz.columns())
    if missing:
        raise KeyError(f"no registered program produces {', '.join(missing)}")
    return fz


def run_chain(log: DemoLog, track: DemoTrack, skills: Sequence[tuple[str, Fit]], *,
              horizon_factor: float = 1.5, topics: dict[str, str] | None = None,
              goals: Mapping[str, GoalSpec] | None = None,
              switches: Sequence[Callable[[dict], bool] | None] | None = None,
              points: list | None = None, level: PhaseLevel | None = None,
              observer: Callable[[int, int, Episode, dict | None], None] | None = None,
              on_horizon: str = "fail", lengths: Mapping[str, int] | None = None
              ) -> list[SkillOutcome]:
    """Run `skills` ((segment, fit) in the task's order, consecutive) as one episode from the
    first one's saved start state of `log` (see the module docstring); one SkillOutcome per
    skill, in order.

    `skills` may be skills of the phase level (`level`, a selection's: model/phases.py; or,
    without it, the robot's phases each alone): the chain starts at the first one's segment's
    saved start (it must be the segment's first skill), each one's horizon is from its phases'
    steps in this log (all visits), its goal test the robot's of its last phase
    (`Robot.goal(phase)`: where the demonstrator ends it; a segment's last phase: the
    segment's) unless `goals` gives one.
    goals: segment -> its derived goal test (`closedloop/goaltests.py`); a segment without one
    is judged by the robot's (the demonstrator's rule).
    switches: one per skill, or None: a skill whose entry is a callable hands over to the next
    when it answers True on the step's online features (`--termination learned`: the next
    skill's initiation classifier), checked before the step's action, instead of when its goal
    test holds (end reason "switch"; its goal residual there is still measured); a None entry
    (the last skill's) ends by the goal test.
    points: a list that gets the tracked points (`Episode.points()`: base, end effector) of
    every state the episode visits, the start's first (the report draws the path).
    observer: called as observer(k, step, ep, phi) with skill k's every state before its
    action (phi: the step's online features), and once where skill k ended (phi None: the
    state the next skill starts from, or the horizon's), to measure what the outcomes do not
    keep (studies/push_chain); it must not change `ep`.
    on_horizon: "fail" (a skill whose horizon runs out fails the episode: the skills after it
    do not run) or "next" (the next skill takes over there, as at its goal test; the outcome
    keeps reached False and end reason "horizon"), so that the task's own goal, the last
    skill's test, judges the episode.
    lengths: the steps each skill's horizon is a multiple of (default: its steps in this log;
    a hand-over at the horizon must not know how long the demonstrator took from this start,
    so evaluate passes the training demonstrations' there)."""
    robot = log.robot
    segments = [s for s, _ in skills]
    level = phase_level_of(robot, segments, level)
    order = chain_order(robot, segments, level)
    if not consecutive(segments, order):
        raise ValueError(f"cannot chain {', '.join(segments) or 'no segments'}: not "
                         f"consecutive segments of {', '.join(order)}")
    if on_horizon not in ON_HORIZON:
        raise ValueError(f"on_horizon {on_horizon!r}: one of {', '.join(ON_HORIZON)}")
    if switches is not None and len(switches) != len(skills):
        raise ValueError(f"{len(switches)} switches for {len(skills)} skills")
    switches = list(switches) if switches is not None else [None] * len(skills)
    goals = goals or {}
    skill_of = level.segment if level is not None else (lambda s: s)
    start_skill = skill_of(segments[0])
    if level is not None and not level.first_of_segment(segments[0]):
        raise ValueError(f"a chain of phases starts at a skill's first phase (its saved "
                         f"state), not at {segments[0]!r}")
    first = log.spans[start_skill]
    fz = chain_featurizer([f for _, f in skills], topics or dict(robot.topics),
                          robot.parameters())
    if lengths is not None:
        lengths = dict(lengths)
    elif level is not None:
        per_phase = phase_steps(log)
        lengths = {s: level.steps(s, per_phase) for s in segments}
    else:
        lengths = {s: log.spans[s].n_steps for s in segments}
    horizons = [math.ceil(horizon_factor * max(lengths.get(s, 0), 1)) for s in segments]
    out: list[SkillOutcome] = []
    ep = restore_segment_start(log, start_skill)
    try:
        online = OnlineFeatures(ep, fz, log.demo_id, robot=robot)
        prime(fz, log.path, round(first.first_step / ep.cfg.control_rate_hz * 1e9))
        held = robot.held_commands(track.commands, first.first_step)
        step = first.first_step
        if points is not None:
            points.append(ep.points()[:2])
        k, pending = 0, None   # pending: a step's (data, phi) a switch read, for the next skill
        while k < len(skills):
            segment, fit = skills[k]
            seg_index = robot.skill_index(skill_of(segment))
            ep.skill = seg_index   # the segment clock the messages carry
            spec = goals.get(segment)
            goal = (spec.test(robot) if spec is not None
                    else robot.goal(segment if level is None else level.last_phase(segment)))
            switch = switches[k]
            actuator = robot.actuator(fit.motor, fit.motor_columns, held)
            policy_basis = fit.pi_basis
            cols = list(policy_basis.columns)
            start, reason, off = step, END_HORIZON, []
            for _ in range(horizons[k]):
                if switch is None and goal.reached(ep):
                    reason = END_GOAL
                    break
                data, phi = pending if pending is not None else online.step(step)
                pending = None
                if observer is not None:
                    observer(k, step, ep, phi)
                if switch is not None and switch(phi):
                    reason, pending = END_SWITCH, (data, phi)
                    break
                x = np.array([[np.nan if phi[c] is None else phi[c] for c in cols]])
                m = np.array([phi[c] for c in actuator.level_columns])
                a = (policy_basis.dense(x) @ fit.w_policy)[0]
                levels = actuator.next_levels(m, a)
                cmd = actuator.drive(levels, ep)
                ep.send(cmd)
                online.command(data, actuator.logged(seg_index, cmd))
                held = actuator.held(cmd)   # what the next skill's actuator holds
                off.append(leaves_support(fit, phi))
                ep.advance()
                step += 1
                if points is not None:
                    points.append(ep.points()[:2])
            reached = reason != END_HORIZON
            if observer is not None:
                observer(k, step, ep, None)
            out.append(SkillOutcome(segment, fit.abstraction, start, step, horizons[k], reached,
                                    reason, float(goal.residual(ep)),
                                    float(np.mean(off)) if off else float("nan")))
            k += 1
            if not reached and on_horizon == "fail":
                break
        for segment, fit in skills[k:]:
            out.append(SkillOutcome(segment, fit.abstraction, None, None,
                                    horizons[segments.index(segment)], False, END_NOT_RUN,
                                    float("nan"), float("nan")))
    finally:
        ep.close()
    return out

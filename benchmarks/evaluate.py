"""What `sas-pipe evaluate --spaces all` costs: per rollout, per control step, and in total.

    python benchmarks/evaluate.py RUN_DIR [--sample 2] [--spaces 20] [--segments 6]
                                  [--starts 10] [--workers 2]

RUN_DIR needs a selection and held-out logs in RUN_DIR/evaluate/logs (run `sas-pipe evaluate`
once). Two figures:

1. Measured here: `--sample` rollouts per segment (its chosen space, and the worst-ranked
   one, which usually fails and so runs the whole horizon), from the first held-out start,
   in this process on one core, timed in CPU seconds (time.process_time) and wall seconds.
   CPU time is the figure that does not depend on what else the machine runs; the shared
   machine this project is measured on was at times loaded 5-8x, which multiplies wall time.
2. Projected: the job of `--spaces` spaces x `--segments` segments x `--starts` starts with
   `--workers` workers = rollouts x (CPU s per control step) x (control steps per rollout) /
   workers. The steps per rollout come from RUN_DIR/evaluate/evaluation.parquet when it holds
   an evaluation of every eligible space (its real mix of successes, which stop early, and
   failures, which run 1.5x the demonstrated length), otherwise from the sample. Also printed:
   the measured wall time of that evaluation's rollouts (sum of wall_s / workers).

Target: under 30 minutes for 20 spaces x 6 segments x 10 starts with 2 workers.

    python benchmarks/evaluate.py RUN_DIR --profile [--segment turn] [--starts 3]
                                  [--profile-spaces Arm,HandleWristBlobDistance]

`--profile`: where a rollout's control step goes, in a space without image programs and one
with them (by default the segment's best-ranked eligible space of each kind), rolled out from
the first `--starts` held-out starts in this process. Each part's CPU time (time.process_time,
which the machine's load changes far less than wall time) is taken by timers wrapped around
the public functions that do it, exclusive of the parts nested in it: physics
(`Episode.physics`: a control step's stepSimulation calls, one timer for all of them; the
latch's check after each is timed apart), rendering (getCameraImage), ray casting
(rayTestBatch: PyBullet's work for the sonar's rays and the beam, a sensor's simulation as
rendering is), image encoding (the frames' encoding, and the programs' decoding), the
simulator's sensor reads (joints, the sonar's own part: its rays' geometry, the nearest hit
and the noise; contact queries, the cameras' poses and noise, the rest of `Episode.observe`),
the floor view the renderer is given, the door's latch (checked after every physics step), the messages
(building them, and CDR and back where that runs), the online featurizer, the policy (its
basis, weights and support check), actuation and the goal test; bookkeeping is the rest of the
step. The timers' own cost (a clock reading is over a microsecond) is measured first and taken
out. Printed: ms per step and the share of each, and what is neither physics nor the
sensors' rendering (the cameras' getCameraImage, the sonar's and the beam's rayTestBatch: the
simulator producing a reading, the sonar's counterpart of a rendered frame) against the bound,
at most 20 % of a step, and beside it the share with ray casting counted as the rollout's own,
from rollouts with only physics, rendering and ray casting timed; then the
same rollouts again with every part timed, for where the rest goes. Only the loop's steps are
timed (the restore of the start state and the replay that primes the programs are not).
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from collections import defaultdict
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])
# One thread per library, set before numpy, polars or the simulator load: a figure is one
# core's, and two runs side by side do not compete inside each other's thread pools.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "POLARS_MAX_THREADS",
             "RAYON_NUM_THREADS"):
    os.environ[_var] = "1"


def _sample(run_dir: Path, per_segment: int) -> list[dict]:
    import polars as pl

    from sas_pipe.artifacts.evaluation import EVALUATE_DIR
    from sas_pipe.artifacts.selection import load_fits, load_selection
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.rollout import rollout
    from sas_pipe.closedloop.startstate import read_demo_log
    from sas_pipe.robot.spangle.constants import SEGMENTS

    logs = sorted((run_dir / EVALUATE_DIR / "logs").glob("*.mcap"))
    if not logs:
        sys.exit(f"error: no held-out logs in {run_dir / EVALUATE_DIR / 'logs'}; run "
                 "`sas-pipe evaluate RUN_DIR` once")
    sel = load_selection(run_dir)
    fits = load_fits(run_dir)
    log = read_demo_log(logs[0])   # the start states and the demonstrated track, as evaluate reads them
    track = read_track(log.path, log.record_config().control_rate_hz,
                       max(s.last_step for s in log.spans.values()) + 1)
    out = []
    for seg in SEGMENTS:
        ranked = sel.filter((pl.col("segment") == seg) & pl.col("eligible")
                            & pl.col("rank").is_not_null()).sort("rank")["abstraction"]
        names = list(dict.fromkeys([ranked[0], ranked[-1], *ranked[1:-1]]))[:per_segment]
        for name in names:
            c0, t0 = time.process_time(), time.perf_counter()
            res = rollout(log, track, seg, fits[(seg, name)])
            cpu, wall = time.process_time() - c0, time.perf_counter() - t0
            out.append({"segment": seg, "abstraction": name, "steps": res.steps,
                        "success": res.success, "cpu_s": cpu, "wall_s": wall})
            print(f"  {seg:<11} {name:<24} {res.steps:4d} steps "
                  f"{'success' if res.success else 'failure'}: {cpu:6.2f} s CPU "
                  f"({1e3 * cpu / max(res.steps, 1):5.1f} ms/step), {wall:6.2f} s wall")
    return out


NEITHER_BOUND = 0.20   # share of a control step neither physics nor the sensors' rendering (issue 31)
PHYSICS, RENDERING = "physics", "rendering"
RAYS = "ray casting (rayTestBatch)"   # PyBullet's work for the sonar and the beam


class _Parts:
    """CPU seconds (time.process_time) of each part of a control step, each exclusive of the
    timed parts nested in it; counted only while `active`. A reading of the clock costs over
    a microsecond: `calibrate()` measures what a timed call adds inside its own window and
    around it, and `ms()` takes both out (the parts' own and their parents')."""

    def __init__(self) -> None:
        self.cpu: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self.kids: dict[str, int] = defaultdict(int)   # timed calls made directly inside
        self.active = False
        self.inside = self.per_call = 0.0
        self._stack: list[list] = []
        self._undo: list[tuple] = []

    def clear(self) -> None:
        self.cpu.clear()
        self.calls.clear()
        self.kids.clear()

    def wrap(self, owner, attr: str, part: str) -> None:
        """Time owner.attr (a function of a module or class, or a client's method) as `part`;
        nothing if owner has no such attribute (older code)."""
        fn = getattr(owner, attr, None)
        if fn is None:
            return
        stack, clock = self._stack, time.process_time

        @functools.wraps(fn)
        def timed(*args, **kwargs):
            if not self.active:
                return fn(*args, **kwargs)
            t0 = clock()
            stack.append([0.0, 0])
            try:
                return fn(*args, **kwargs)
            finally:
                dt = clock() - t0
                inner, n = stack.pop()
                self.cpu[part] += dt - inner
                self.calls[part] += 1
                self.kids[part] += n
                if stack:
                    stack[-1][0] += dt
                    stack[-1][1] += 1

        self._undo.append((owner, attr, owner.__dict__.get(attr) if isinstance(owner, type)
                           else fn))
        setattr(owner, attr, timed)

    def unwrap(self) -> None:
        for owner, attr, fn in reversed(self._undo):
            if fn is None:
                delattr(owner, attr)
            else:
                setattr(owner, attr, fn)
        self._undo.clear()

    def calibrate(self, n: int = 20000, repeats: int = 5) -> None:
        """The timers' own CPU per call: inside the timed window, and in all (the least of
        `repeats` runs of `n` calls of a timed no-op against the plain one)."""

        class Probe:
            def noop(self) -> None:
                return None

        probe, clock = Probe(), time.process_time
        plain = Probe.noop
        timer = _Parts()
        timer.wrap(Probe, "noop", "probe")
        inside = per_call = float("inf")
        for _ in range(repeats):
            timer.clear()
            timer.active = True
            t0 = clock()
            for _ in range(n):
                probe.noop()
            wrapped = clock() - t0
            timer.active = False
            Probe.noop, saved = plain, Probe.noop
            t0 = clock()
            for _ in range(n):
                probe.noop()
            bare = clock() - t0
            Probe.noop = saved
            inside = min(inside, max(0.0, (timer.cpu["probe"] - bare) / n))
            per_call = min(per_call, max(0.0, (wrapped - bare) / n))
        timer.unwrap()
        self.inside, self.per_call = inside, per_call

    def ms(self, total_s: float, steps: int) -> dict[str, float]:
        """ms per step of each part, the timers' cost taken out, and of the rest of the
        step's `total_s` (bookkeeping)."""
        out = {k: 1e3 * (v - self.calls[k] * self.inside
                         - self.kids[k] * (self.per_call - self.inside)) / steps
               for k, v in self.cpu.items()}
        own = total_s - sum(self.calls.values()) * self.per_call
        out["bookkeeping (the rest)"] = 1e3 * own / steps - sum(out.values())
        return out


def _code_parts(parts: _Parts) -> None:
    """Timers on the parts of a step (the renderer's call is wrapped per episode)."""
    from sas_pipe.closedloop import online, rollout
    from sas_pipe.model.basis import Basis
    from sas_pipe.programs import blob_detect
    from sas_pipe.programs.step import StepFeaturizer
    from sas_pipe.robot.spangle import mcap_log, sensors
    from sas_pipe.robot.spangle.actuate import Actuator
    from sas_pipe.robot.spangle.episode import Episode
    from sas_pipe.robot.spangle.goals import GoalTest
    from sas_pipe.robot.spangle.robot import Robot
    from sas_pipe.robot.spangle.world import World

    for owner, attr, part in [
            (mcap_log, "encode_png", "image encoding"),
            (mcap_log, "encode_image", "image encoding"),
            (blob_detect, "decode_bgr", "image encoding"),
            (Robot, "joint_states", "sensor reads: joints"),
            (Robot, "gripper_opening", "sensor reads: joints"),
            (World, "update_latch", "latch (after each physics step)"),
            (World, "show_floor_from", "floor view (for the renderer)"),
            (sensors.StereoCamera, "floor_start_x", "floor view (for the renderer)"),
            (sensors.SonarRing, "read", "sensor reads: sonar (ours)"),
            (sensors.ContactSensors, "read", "sensor reads: contacts"),
            (sensors.StereoCamera, "render", "sensor reads: camera noise"),
            (sensors.StereoCamera, "optical_poses", "sensor reads: camera poses"),
            (Episode, "observe", "sensor reads: noise, rest"),
            (online.OnlineFeatures, "messages", "messages"),
            (mcap_log.McapSink, "control_step", "messages"),
            (StepFeaturizer, "update", "featurizer"),
            (StepFeaturizer, "features", "featurizer"),
            (StepFeaturizer, "end_step", "featurizer"),
            (Basis, "dense", "policy"),
            (rollout, "leaves_support", "policy"),
            (rollout, "off_support_steps", "policy"),
            (Actuator, "next_levels", "actuation"),
            (Actuator, "command", "actuation"),
            (Robot, "command_base", "actuation"),
            (Robot, "command_arm", "actuation"),
            (GoalTest, "reached", "goal test"),
            (GoalTest, "residual", "goal test")]:
        parts.wrap(owner, attr, part)


def _profile_spaces(run_dir: Path, segment: str, names: list[str] | None) -> list[str]:
    """The spaces to profile: `names`, or the segment's best-ranked eligible space without
    image programs and the best-ranked with them."""
    import polars as pl

    from sas_pipe.artifacts.selection import load_fits, load_selection
    from sas_pipe.closedloop.rollout import sensor_featurizer
    from sas_pipe.robot.spangle.constants import TOPIC_CAMERA_LEFT_IMAGE, TOPIC_CAMERA_RIGHT_IMAGE

    if names:
        return names
    fits = load_fits(run_dir)
    sel = load_selection(run_dir)
    ranked = sel.filter((pl.col("segment") == segment) & pl.col("eligible")
                        & pl.col("rank").is_not_null()).sort("rank")["abstraction"].to_list()
    kinds: dict[bool, str] = {}
    for name in ranked:
        fit = fits[(segment, name)]
        topics = sensor_featurizer(fit.state_columns, None, fit.motor).input_topics
        images = bool({TOPIC_CAMERA_LEFT_IMAGE, TOPIC_CAMERA_RIGHT_IMAGE} & set(topics))
        kinds.setdefault(images, name)
    return [kinds[k] for k in (False, True) if k in kinds]


def profile(run_dir: Path, segment: str, starts: int, names: list[str] | None) -> bool:
    """Print the profile of a control step (module docstring); True if every space is within
    the bound."""
    from sas_pipe.artifacts.evaluation import EVALUATE_DIR
    from sas_pipe.artifacts.selection import load_fits
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.rollout import rollout
    from sas_pipe.closedloop.startstate import read_demo_log

    logs = sorted((run_dir / EVALUATE_DIR / "logs").glob("*.mcap"))[:starts]
    if not logs:
        sys.exit(f"error: no held-out logs in {run_dir / EVALUATE_DIR / 'logs'}; run "
                 "`sas-pipe evaluate RUN_DIR` once")
    fits = load_fits(run_dir)
    spaces = _profile_spaces(run_dir, segment, names)
    starts_read = []
    for path in logs:
        log = read_demo_log(path)
        starts_read.append((log, read_track(log.path, log.record_config().control_rate_hz,
                                            max(s.last_step for s in log.spans.values()) + 1)))
    parts = _Parts()
    parts.calibrate()
    print(f"the timers' own CPU, taken out of every part: {1e6 * parts.per_call:.2f} us a "
          f"timed call, {1e6 * parts.inside:.2f} us of it inside the part")

    def run(fit) -> tuple[dict[str, float], list[str]]:
        parts.clear()
        total, steps, outcomes = 0.0, 0, []
        for log, track in starts_read:
            clock: list[float] = []

            def start(i, ep, clock=clock):
                if i == 0:   # the restored start: the loop's first step begins here
                    parts.wrap(ep.p, "getCameraImage", RENDERING)
                    parts.wrap(ep.p, "rayTestBatch", RAYS)
                    parts.active = True
                    clock.append(time.process_time())

            res = rollout(log, track, segment, fit, observer=start)
            parts.active = False
            total += time.process_time() - clock[0]
            steps += res.steps
            outcomes.append(f"{res.steps}{'+' if res.success else '-'}")
        return parts.ms(total, steps), outcomes

    def neither(ms: dict[str, float], *also: str) -> tuple[float, float]:
        rest = sum(ms.values()) - sum(ms.get(k, 0.0) for k in (PHYSICS, RENDERING, *also))
        return rest, rest / sum(ms.values())

    # First only physics and rendering are timed (the bound's figure, the least disturbed by
    # the timers), then every part (where the rest goes).
    from sas_pipe.robot.spangle.episode import Episode

    met = True
    try:
        parts.wrap(Episode, "physics", PHYSICS)
        bound = {name: run(fits[(segment, name)]) for name in spaces}
        _code_parts(parts)
        for name in spaces:
            ms0, outcomes = bound[name]
            rest0, share0 = neither(ms0, RAYS)
            ok = share0 <= NEITHER_BOUND
            met &= ok
            print(f"{segment} / {name}: {len(starts_read)} rollouts ({', '.join(outcomes)} "
                  f"steps, +success), {sum(ms0.values()):.2f} ms CPU per step: physics "
                  f"{ms0.get(PHYSICS, 0.0):.2f}, rendering {ms0.get(RENDERING, 0.0):.2f}, "
                  f"ray casting {ms0.get(RAYS, 0.0):.2f}, neither {rest0:.2f} ms = "
                  f"{100 * share0:.1f} % (bound {100 * NEITHER_BOUND:.0f} %: "
                  f"{'met' if ok else 'NOT met'}); with ray casting counted as the rollout's "
                  f"own {100 * neither(ms0)[1]:.1f} %")
            ms, _ = run(fits[(segment, name)])
            step_ms = sum(ms.values())
            print(f"  every part timed (again): {step_ms:.2f} ms per step")
            for k, v in sorted(ms.items(), key=lambda kv: -kv[1]):
                print(f"  {k:<32} {v:7.3f} ms {100 * v / step_ms:5.1f} %")
            rest, share = neither(ms, RAYS)
            print(f"  neither physics nor rendering (cameras and rays): {rest:.2f} ms, "
                  f"{100 * share:.1f} % of a step")
            rest, share = neither(ms)
            print(f"  ray casting counted as the rollout's own: {rest:.2f} ms, "
                  f"{100 * share:.1f} % of a step")
    finally:
        parts.unwrap()
    return met


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--sample", type=int, default=2, help="rollouts measured per segment")
    ap.add_argument("--spaces", type=int, default=20)
    ap.add_argument("--segments", type=int, default=6)
    ap.add_argument("--starts", type=int, default=None,
                    help="starts of the projection (default 10), or held-out starts rolled "
                         "out by --profile (default 3)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--profile", action="store_true",
                    help="where a control step goes (module docstring), not the projection")
    ap.add_argument("--segment", default="turn", help="--profile: the segment rolled out")
    ap.add_argument("--profile-spaces", default="",
                    help="--profile: comma-separated spaces (default: the best-ranked without "
                         "image programs and the best-ranked with them)")
    args = ap.parse_args()
    args.starts = args.starts if args.starts is not None or args.profile else 10
    if args.profile:
        names = [n for n in args.profile_spaces.split(",") if n]
        met = profile(args.run_dir, args.segment, args.starts or 3,
                      names or None)
        print(f"load average {os.getloadavg()[0]:.1f}")
        sys.exit(0 if met else 1)

    import polars as pl

    print(f"sampled rollouts (one core, {args.sample} per segment):")
    rows = _sample(args.run_dir, args.sample)
    cpu = sum(r["cpu_s"] for r in rows)
    steps = sum(r["steps"] for r in rows)
    ms_step = 1e3 * cpu / steps
    print(f"CPU per control step: {ms_step:.2f} ms ({steps} steps, {cpu:.1f} s CPU); wall "
          f"{1e3 * sum(r['wall_s'] for r in rows) / steps:.2f} ms (load average "
          f"{os.getloadavg()[0]:.1f})")
    steps_per = steps / len(rows)
    source = "the sample"
    from sas_pipe.artifacts.evaluation import (
        EVALUATE_DIR,
        EVALUATION_FILE,
        OTHER_ROLE,
        REPLAY_ROLE,
    )

    ev = args.run_dir / EVALUATE_DIR / EVALUATION_FILE
    if ev.is_file():
        t = pl.read_parquet(ev).filter(pl.col("role") != REPLAY_ROLE)
        if t.filter(pl.col("role") == OTHER_ROLE).height:
            steps_per = float(t["steps"].mean())
            source = f"{ev} ({t.height} rollouts, {t['success'].mean():.0%} successes)"
            print(f"that evaluation: {t.height} policy rollouts, {int(t['steps'].sum())} steps, "
                  f"{t['wall_s'].sum():.0f} s of rollout wall time = "
                  f"{t['wall_s'].sum() / args.workers / 60:.1f} min with {args.workers} "
                  f"workers at the load it ran under; {t['wall_s'].mean():.2f} s wall per "
                  "rollout")
    n = args.spaces * args.segments * args.starts
    total = n * steps_per * ms_step / 1e3 / args.workers
    print(f"steps per rollout: {steps_per:.0f} (from {source})")
    print(f"cost per rollout: {steps_per * ms_step / 1e3:.2f} s CPU")
    print(f"projected: {args.spaces} spaces x {args.segments} segments x {args.starts} starts = "
          f"{n} rollouts with {args.workers} workers: {total / 60:.1f} min "
          f"(target 30 min: {'met' if total < 1800 else 'NOT met'})")


if __name__ == "__main__":
    main()

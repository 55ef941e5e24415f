"""How often does the demonstrator's arm PID run at its velocity limit? Per arm segment and phase,
over the training demonstrations.

    python studies/arm_saturation/run.py RUN_DIR [--segments grasp,turn,reposition]

Each training log's segment is replayed from its saved start with its own logged commands (the
replay reproduces the logged path), with the demonstrator's controller state restored and run
beside it: at every step `Demonstrator.step` computes the command it would send from the true
state (nothing it computes is sent). Its `ArmPID` forms u = KP e + KI int(e) + KD de/dt and,
where some joint's |u| exceeds its share of the velocity limit (`rate` x limit), scales the whole
vector down until the largest one is at it. Printed: the fraction of steps where it did (the
command then is the limit times a direction, not a linear function of the error), per phase.

A linear policy can represent the demonstrator's command as a function of its error only where
it is not scaled (studies/oracle_state: given the command itself, the grasp fit succeeds
from 10 of 10 starts; given the unscaled u, 3 of 10).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import numpy as np


def load_start_log(path: str | Path):
    """A log's saved start states and its demonstrated track, as evaluate reads them."""
    from sas_pipe.closedloop.demotrack import read_track
    from sas_pipe.closedloop.startstate import read_demo_log

    log = read_demo_log(path)
    n = max(s.last_step for s in log.spans.values()) + 1
    return log, read_track(log.path, log.record_config().control_rate_hz, n)

def beside_replay(log, track, segment: str, per_step, prepare=None) -> list:
    """The segment replayed from its saved start with its own logged commands, the
    demonstrator's controller state restored and run beside it: per step, per_step(d, step)
    (it calls d.step; nothing the demonstrator computes is sent). prepare(d), if given, runs
    once before the first step (to watch its parts)."""
    from sas_pipe.closedloop.rollout import apply_logged_command
    from sas_pipe.closedloop.startstate import restore_segment_start

    ep = restore_segment_start(log, segment)
    try:
        d = ep.demo
        d.load_state_dict(log.states[segment][1]["demonstrator"])
        if prepare is not None:
            prepare(d)
        out = []
        span = log.spans[segment]
        for step in range(span.first_step, span.last_step + 1):
            out.append(per_step(d, step))
            apply_logged_command(ep, track, step)
        return out
    finally:
        ep.close()


def scaled_steps(log, track, segment: str) -> list[tuple[str, bool]]:
    """(phase, scaled?) per step of the segment's replay."""
    calls: list[bool] = []

    def watch(d):
        pid = d.pid

        class Watched:        # the demonstrator's own PID, its output's scaling recorded
            def __call__(self, target, q, rate=1.0):
                out = pid(target, q, rate)
                calls.append(bool(np.max(np.abs(out) / (rate * pid.limits)) > 1.0 - 1e-9))
                return out
        d.pid = Watched()

    def per_step(d, step):
        phase = d.phase
        calls.clear()
        d.step(step)
        return phase, calls[0]
    return beside_replay(log, track, segment, per_step, watch)


def main() -> None:

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--segments", default="grasp,turn,reposition")
    args = ap.parse_args()
    logs = [load_start_log(str(p)) for p in sorted((args.run_dir / "logs").glob("*.mcap"))]
    print(f"{len(logs)} training demonstrations of {args.run_dir}")
    print("| segment | phase | steps | PID command scaled to the limit |")
    print("| --- | --- | ---: | ---: |")
    for segment in args.segments.split(","):
        per: dict[str, list[bool]] = {}
        for log, track in logs:
            for phase, scaled in scaled_steps(log, track, segment):
                per.setdefault(phase, []).append(scaled)
        every = [s for v in per.values() for s in v]
        for phase, v in per.items():
            print(f"| {segment} | {phase} | {len(v)} | {100 * np.mean(v):.1f} % |")
        print(f"| {segment} | **all** | {len(every)} | **{100 * np.mean(every):.1f} %** |",
              flush=True)


if __name__ == "__main__":
    main()

"""Are segment's extra cuts inside one phase of the demonstrator at its controller's regime
switches (the arm PID's saturation, the base's clamped commands)? docs/segment.md: about 60 % of
the detections off the recorded boundaries lie at the demonstrator's phase changes; this asks
about the others.

    python benchmarks/segment_saturation.py RUN_DIR [--segments approach,grasp,...]
        [--tolerance 5]

RUN_DIR: a run with logs, feature tables and `segmentation/segments.parquet`. Every log's arm
segments are replayed from their saved starts with the demonstrator beside them
(benchmarks/arm_saturation.py's `scaled_steps`): per step its phase and whether its PID command
was scaled down to the velocity limit. Where the scaling starts or stops, the command changes
from the limit times a direction to a linear function of the error (or back): a kink no one
linear policy fits, so a changepoint model may cut there.

In the base's segments (approach, push, traverse) the demonstrator's speed and turn commands are
clamps and proportional laws (min / max / clip of a gain times an error, fixed creeping rates),
so the same kind of switch is where a command starts or stops being constant: each step's regime
is, per command, "held" (the noise-free command equals the step before's to 1e-9) or "moving",
from the demonstrator run beside the replay (its commands are not sent; the logged, noisy ones
are), and a switch is a change of that pair.

The recorder clips the noisy commands to the robot's limits, which the demonstrator's own
commands do not show (its turn command in the approach's first steps is beyond the limit and
logged as exactly +-1.0). So the left-over detections are also matched to the logged tables'
clamp changes (benchmarks/segment_strength.py's `clamp_changes`: a logged command level starts
or stops being constant and non-zero), counted where no regime switch is near, with their own
baseline.

Each detection inside those segments (a detected segment's first step) is matched one-to-one
within +-tolerance steps, first to a recorded boundary, then to a phase change of the replay;
a detection left over is "at a regime switch" if some switch is within +-tolerance. The
baseline is what a detection at a random step would score: the share of the segments' steps,
more than the tolerance from every recorded boundary and phase change, that are within it of a
switch. Printed per segment.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])
import numpy as np
import polars as pl

from benchmarks._scripts import bench_module as _bench_module


def changes(first_step: int, values: list) -> list[int]:
    """Steps (absolute) where values[i] differs from values[i - 1]."""
    return [first_step + i for i in range(1, len(values)) if values[i] != values[i - 1]]


def near(step: int, events: list[int], tol: int) -> bool:
    return any(abs(step - e) <= tol for e in events)


def classify(found: list[int], truth: list[int], phases: list[int], switches: list[int],
             tol: int, clamps: list[int] = ()) -> Counter:
    """Counts of the detections `found` by what explains them (see module doc); with `clamps`,
    also the left-over detections near none of the switches but near one of those."""
    match = _bench_module("segment").match
    out: Counter = Counter()
    _, n_rec = match(truth, found, tol)
    _, n_both = match(truth + phases, found, tol)
    out["recorded"] += n_rec
    out["phase"] += n_both - n_rec
    left = [f for f in found if not near(f, truth + phases, tol)]
    # the one-to-one matches may leave a detection unmatched although an event is near (two
    # detections at one change): those count as neither, as in benchmarks/segment.py
    out["unmatched"] += len(found) - n_both
    out["unmatched_near_switch"] += sum(near(f, switches, tol) for f in left)
    out["unmatched_near_clamp_only"] += sum(near(f, list(clamps), tol)
                                            and not near(f, switches, tol) for f in left)
    out["unmatched_far_from_events"] += len(left)
    return out


def offsets(found: list[int], truth: list[int], phases: list[int], switches: list[int],
            tol: int) -> list[int]:
    """For each detection far from every recorded boundary and phase change but near a switch:
    detection minus the nearest switch (negative: the cut comes first)."""
    return [min((f - s for s in switches), key=abs) for f in found
            if not near(f, truth + phases, tol) and near(f, switches, tol)]


def _spread(v: list[int]) -> str:
    return f"{np.median(v):+.0f} ({min(v):+d}, {max(v):+d})" if v else "-"


ARM_SEGMENTS = ("grasp", "turn", "reposition")


def base_regimes(log, track, segment: str) -> list[tuple[str, tuple[bool, bool]]]:
    """(phase, (speed held?, turn held?)) per step of the segment's replay, the demonstrator's
    noise-free commands computed beside it (nothing it computes is sent)."""
    prev: list = []

    def per_step(d, step):
        phase = d.phase
        cmd = d.step(step)
        now = (cmd.speed_m_s, cmd.turn_rad_s)
        held = (False, False) if not prev else tuple(abs(a - b) < 1e-9
                                                     for a, b in zip(now, prev[0]))
        prev[:] = [now]
        return phase, held
    return _bench_module("arm_saturation").beside_replay(log, track, segment, per_step)


def main() -> None:
    from sas_pipe.evaluate.stage import load_start_log

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--segments", default="approach,grasp,turn,reposition,push,traverse")
    ap.add_argument("--tolerance", type=int, default=5)
    args = ap.parse_args()
    tol = args.tolerance
    from sas_pipe.constants import SEGMENTS
    unknown = [s for s in args.segments.split(",") if s not in SEGMENTS]
    if unknown:
        sys.exit(f"error: --segments: no segment {unknown[0]!r} (one of {', '.join(SEGMENTS)})")
    seg_file = args.run_dir / "segmentation" / "segments.parquet"
    if not seg_file.is_file():
        sys.exit(f"error: {args.run_dir}: no segmentation/segments.parquet; run `sas-pipe "
                 f"segment {args.run_dir}` first")
    arm_saturation = _bench_module("arm_saturation")
    strength = _bench_module("segment_strength")
    segs = pl.read_parquet(seg_file)
    tot: dict[str, Counter] = {s: Counter() for s in args.segments.split(",")}
    lags: dict[str, list[int]] = {}
    for path in sorted((args.run_dir / "logs").glob("*.mcap")):
        log, track = load_start_log(str(path))
        demo = log.demo_id
        starts = segs.filter(pl.col("demo_id") == demo).sort("start_step")["start_step"].to_list()
        if not starts:
            sys.exit(f"error: {args.run_dir}: no detected segments for {demo}")
        starts = starts[1:]      # the demonstration's first step is no boundary
        table = args.run_dir / "features" / f"{demo}.parquet"
        clamps = ([int(c) for c in strength.clamp_changes(table)] if table.is_file() else [])
        spans = [log.spans[s] for s in log.spans]
        truth = sorted(sp.first_step for sp in spans)[1:]
        for segment, t in tot.items():
            span = log.spans[segment]
            rows = (arm_saturation.scaled_steps(log, track, segment) if segment in ARM_SEGMENTS
                    else base_regimes(log, track, segment))
            phases = changes(span.first_step, [p for p, _ in rows])
            # a base regime's first step (its "held" needs the step before) is no switch
            switches = changes(span.first_step, [s for _, s in rows])
            if segment not in ARM_SEGMENTS:
                switches = [w for w in switches if w != span.first_step + 1]
            inside = [f for f in starts if span.first_step <= f <= span.last_step]
            t.update(classify(inside, truth, phases, switches, tol, clamps))
            lags.setdefault(segment, []).extend(offsets(inside, truth, phases, switches, tol))
            t["switches"] += len(switches)
            t["phase_changes"] += len(phases)
            steps = range(span.first_step, span.last_step + 1)
            off = [s for s in steps if not near(s, truth + phases, tol)]
            t["steps_off"] += len(off)
            t["steps_off_near_switch"] += sum(near(s, switches, tol) for s in off)
            t["steps_off_near_clamp_only"] += sum(near(s, clamps, tol) and not near(s, switches, tol)
                                                  for s in off)
        print(f"{demo}: " + ", ".join(f"{s} {dict(c)['unmatched_near_switch'] if c else 0}"
                                      for s, c in tot.items()), file=sys.stderr, flush=True)
    print(f"\n| segment | detections | at a recorded boundary | at a phase change | neither | "
          f"neither, and more than {tol} from every event | of those, within {tol} of a "
          f"regime switch | detection - switch: median (min, max) | baseline (random step) | "
          f"regime switches | phase changes | of the rest, within {tol} of a logged clamp "
          f"change | its baseline |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | "
          "---: |")
    for segment, t in tot.items():
        n = t["recorded"] + t["phase"] + t["unmatched"]
        far = t["unmatched_far_from_events"]
        print(f"| {segment} | {n} | {t['recorded']} | {t['phase']} | {t['unmatched']} | {far} | "
              f"{t['unmatched_near_switch']} ({t['unmatched_near_switch'] / max(far, 1):.0%}) | "
              f"{_spread(lags.get(segment, []))} | "
              f"{t['steps_off_near_switch'] / max(t['steps_off'], 1):.0%} | {t['switches']} | "
              f"{t['phase_changes']} | {t['unmatched_near_clamp_only']} | "
              f"{t['steps_off_near_clamp_only'] / max(t['steps_off'], 1):.0%} |")


if __name__ == "__main__":
    main()

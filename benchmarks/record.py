"""Record-stage benchmark: real-time factor of one demonstration (one core), and the success
rate over many seeds.

    python benchmarks/record.py                 # RTF (all sensors, cameras off) + 20-seed check
    python benchmarks/record.py --seeds 0       # RTF only
    python benchmarks/record.py --no-timing --first-seed 20 --seeds 20   # seeds 20-39 only

The real-time factor is simulated seconds / seconds spent, for the whole recorder: physics at
240 Hz, sensors, rendering, PNG encoding and MCAP/CDR writing into memory. It is printed for
wall time and for this process's CPU time (the machine may be shared; CPU time is what one core
would need on its own). The success check runs the same seeds the default `sas-pipe record`
would, with cameras off (the cameras do not change the physics or the demonstrator).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
import time
from pathlib import Path

# Run as a script, Python puts benchmarks/ first on sys.path, where benchmarks/select.py would
# shadow the standard library's `select` module (imported by subprocess, hence by scipy).
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

from sas_pipe.logs import LogWriter
from sas_pipe.record import RecordConfig
from sas_pipe.robot.spangle.mcap_log import record_demo


def one(seed: int, cfg: RecordConfig) -> dict:
    buf = io.BytesIO()
    w0, c0 = time.perf_counter(), time.process_time()
    writer = LogWriter(buf)
    ep = record_demo(writer, seed, cfg)
    writer.finish()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    sim = ep.step_count / cfg.control_rate_hz
    return {"seed": seed, "success": ep.demo.success, "failure": ep.demo.failure,
            "sim_s": round(sim, 2), "wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
            "rtf_wall": round(sim / wall, 2), "rtf_cpu": round(sim / cpu, 2),
            "log_mb": round(len(buf.getvalue()) / 1e6, 2),
            "segments": [[n, b - a + 1] for n, a, b in ep.demo.segment_spans(ep.last_step)]}


def render_cost(seed: int, every: int = 20) -> tuple[float, int]:
    """Mean CPU ms of one stereo pair (render + noise, no PNG), over poses of a demonstration."""
    from sas_pipe.robot.spangle.episode import Episode

    ep = Episode(seed, RecordConfig())
    total, n = 0.0, 0
    try:
        for step in range(int(RecordConfig().max_duration_s * 20)):
            if ep.demo.done:
                break
            cmd = ep.demo.step(step)
            ep.robot.command_base(cmd.speed_m_s, cmd.turn_rad_s)
            ep.robot.command_arm(cmd.arm_rad_s, cmd.gripper_m_s)
            if step % every == 0:
                c0 = time.process_time()
                ep.world.show_floor_from(ep.camera.floor_start_x())
                for side in ("left", "right"):
                    ep.camera.render(side)
                total += time.process_time() - c0
                n += 1
            ep.physics(ep.cfg.substeps)
    finally:
        ep.close()
    return 1000 * total / n, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="seed of the timed demonstration")
    ap.add_argument("--seeds", type=int, default=20, help="how many seeds the success check runs")
    ap.add_argument("--first-seed", type=int, default=0, help="first seed of the success check")
    ap.add_argument("--no-timing", action="store_true", help="only the success check")
    args = ap.parse_args()
    timed = () if args.no_timing else (("all sensors (defaults)", RecordConfig()),
                                       ("cameras off", RecordConfig(cameras=False)),
                                       ("cameras at 5 Hz", RecordConfig(camera_rate_hz=5.0)))
    for label, cfg in timed:
        r = one(args.seed, cfg)
        print(f"{label:24s} seed {r['seed']}: {r['sim_s']} s simulated, {r['wall_s']} s wall "
              f"(RTF {r['rtf_wall']}x), {r['cpu_s']} s CPU (RTF {r['rtf_cpu']}x), "
              f"log {r['log_mb']} MB", flush=True)
    if not args.no_timing:
        ms, n = render_cost(args.seed)
        print(f"rendering: {ms:.1f} ms CPU per stereo pair (160x120 x 2, TinyRenderer), mean of "
              f"{n} poses along seed {args.seed}", flush=True)
    if args.seeds > 0:
        ok, short = 0, 0
        seeds = range(args.first_seed, args.first_seed + args.seeds)
        for seed in seeds:
            r = one(seed, RecordConfig(cameras=False))
            ok += r["success"]
            short += any(n < 40 for _, n in r["segments"])
            print(json.dumps(r), flush=True)
        print(f"success: {ok} of {args.seeds} seeds ({seeds.start}-{seeds.stop - 1}); "
              f"demonstrations with a segment < 40 steps: {short}")
    print(f"load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()

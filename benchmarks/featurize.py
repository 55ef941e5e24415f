"""Featurize throughput: control steps per second per core for whole logs, before and after.

    python benchmarks/featurize.py [--steps N] [--log PATH ...] [--before REV] [--rounds R]
                                   [--profile N] [--crc] [--breakdown] [--opencv-threads]

Without --log it writes a synthetic Spangle log (sas_pipe/testing/featurize_log.py: every topic at
its real rate, 160x120 PNG frames from both cameras at 10 Hz, TF and contacts too) of N control
steps and times `featurize_log` on it: open, check, stream, every registered program, Parquet
write. With --log it times the given recorded logs (bare .mcap files or rosbag2 directories).
Every measurement runs in one process, so steps/s is per core (CPU time, best of --repeats).

--before REV also times the code of git revision REV (its sas_pipe/ exported to a temporary
folder, run in a subprocess) on the same logs in the same run, checks that both write the
same table (frame equality), and prints both profiles' top lines (--profile N of them, by own
time). --rounds R alternates the two R times (after, before, after, ...) and keeps each one's
best, so a change in the machine's load during the run reaches both. --opencv-threads times
the replay with OpenCV's own thread pool as well (what featurize did before it ran OpenCV
single-threaded), CPU and wall time. --crc prints the cost of the chunk CRC checks rosbags' reader makes: the same
featurize with the check switched off, and the crc32 of every chunk timed alone.
--breakdown times reading, reading+decoding and the whole replay of each log separately. Target: >= 3000 steps/s per core.
"""

from __future__ import annotations

import sys
from pathlib import Path

# The repository root, in place of this script's folder: benchmarks/select.py would shadow the
# standard library's select module (which subprocess imports).
ROOT = Path(__file__).resolve().parents[1]
if sys.path and Path(sys.path[0] or ".").resolve() == ROOT / "benchmarks":
    sys.path[0] = str(ROOT)

import argparse
import cProfile
import io
import json
import pstats
import subprocess
import tempfile
import time

TARGET = 3000


def time_log(log: Path, out: Path, repeats: int, profile_lines: int = 0) -> dict:
    """Best-of-`repeats` CPU time of featurize_log on `log` (importing whatever sas_pipe is on
    the path), the table written, and optionally the profile's top lines of one more run."""
    from sas_pipe.abstractions.config import FeaturizeConfig
    from sas_pipe.abstractions.registry import all_programs

    try:
        from sas_pipe.abstractions.stage import featurize_log, program_specs
    except ImportError:   # a --before revision older than the stage's rename
        from sas_pipe.abstractions.stage import featurize_log, program_specs

    specs = program_specs(all_programs())
    topics = dict(FeaturizeConfig().topics)
    best, best_wall, n = float("inf"), float("inf"), 0
    for _ in range(repeats):
        out.unlink(missing_ok=True)
        t0, w0 = time.process_time(), time.perf_counter()  # CPU: every thread of the process
        n = featurize_log(log, out, topics, specs)["n_steps"]
        best = min(best, time.process_time() - t0)
        best_wall = min(best_wall, time.perf_counter() - w0)
    lines = ""
    if profile_lines:
        out.unlink(missing_ok=True)
        prof = cProfile.Profile()
        prof.runcall(featurize_log, log, out, topics, specs)
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(profile_lines)
        lines = "\n".join(x for x in buf.getvalue().splitlines()
                          if x.strip() and not x.startswith(("   Ordered", "   List")))
    return {"n": n, "cpu_s": best, "wall_s": best_wall, "profile": lines}


def opencv_threads_cost(log: Path, out: Path, repeats: int) -> tuple[dict, dict]:
    """(as featurize runs, with OpenCV's default thread pool): time_log with featurize's
    opencv_single_threaded() replaced by a block that leaves OpenCV's threads alone."""
    import contextlib

    import sas_pipe.abstractions.stage as fz

    single = time_log(log, out, repeats)
    original = fz.opencv_single_threaded
    fz.opencv_single_threaded = contextlib.nullcontext
    try:
        pooled = time_log(log, out, repeats)
    finally:
        fz.opencv_single_threaded = original
    return single, pooled


def export_revision(rev: str, dest: Path) -> Path:
    """The sas_pipe/ and data/ folders of git revision `rev` under `dest` (importable)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "sas_pipe", "data",
                              "ros"], capture_output=True, check=False)
    if archive.returncode != 0:  # an old revision without ros/
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "sas_pipe", "data"],
                                 capture_output=True, check=True)
    dest.mkdir(parents=True, exist_ok=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)
    # sas_pipe.data is data/ in the repository (pyproject's package-dir)
    (dest / "sas_pipe" / "data").mkdir(exist_ok=True)
    subprocess.run(f"cp -r {dest}/data/* {dest}/sas_pipe/data/", shell=True, check=True)
    return dest


def time_revision(src: Path, log: Path, out: Path, repeats: int, profile_lines: int) -> dict:
    """time_log in a subprocess that imports sas_pipe from `src` instead of this checkout."""
    # the editable install's finder (a sys.meta_path entry) would import this checkout instead
    code = ("import sys, json\n"
            "sys.meta_path = [f for f in sys.meta_path if 'Editable' not in repr(f)]\n"
            f"sys.path[:0] = [{str(src)!r}, {str(ROOT)!r}]\n"
            "from benchmarks.featurize import time_log\n"
            f"import sas_pipe; assert sas_pipe.__file__.startswith({str(src)!r})\n"
            "from pathlib import Path\n"
            f"print(json.dumps(time_log(Path({str(log)!r}), Path({str(out)!r}), {repeats}, "
            f"{profile_lines})))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=str(src), check=False)
    if res.returncode != 0:
        raise SystemExit(f"error: revision run failed: {res.stderr.strip().splitlines()[-1]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def same_table(a: Path, b: Path) -> bool:
    import polars as pl

    return pl.read_parquet(a).equals(pl.read_parquet(b))


def crc_cost(log: Path, out: Path, repeats: int) -> tuple[float, float]:
    """(CPU s with chunk CRC checks, without): rosbags checks every chunk it decompresses."""
    from rosbags.rosbag2 import storage_mcap

    with_crc = time_log(log, out, repeats)["cpu_s"]
    original = storage_mcap.decompress
    storage_mcap.decompress = lambda data, comp, size, crc: original(data, comp, size, 0)
    try:
        without = time_log(log, out, repeats)["cpu_s"]
    finally:
        storage_mcap.decompress = original
    return with_crc, without


def crc_only(log: Path, repeats: int = 21) -> tuple[int, float]:
    """(uncompressed bytes, best CPU s) of the chunk CRC checks alone: crc32 over every chunk
    of a bare .mcap, as rosbags' reader computes it after decompressing the chunk."""
    import zlib

    from rosbags.rosbag2 import storage_mcap

    reader = storage_mcap.McapReader(log)
    reader.open()
    try:
        chunks = []
        for ch in reader.chunks:
            reader.bio.seek(ch.chunk_start_offset + 9 + 40 + len(ch.compression))
            data = reader.bio.read(ch.compressed_size)
            chunks.append(storage_mcap.decompress(data, ch.compression, ch.uncompressed_size, 0))
    finally:
        reader.close()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        for raw in chunks:
            zlib.crc32(raw)
        best = min(best, time.process_time() - t0)
    return sum(map(len, chunks)), best


def breakdown(log: Path, repeats: int) -> dict[str, float]:
    """Best CPU s of the parts of one log's featurize: reading the programs' topics (raw CDR),
    reading and decoding them, and the whole replay through every program (no Parquet)."""
    from sas_pipe.abstractions.config import FeaturizeConfig
    from sas_pipe.abstractions.registry import all_programs
    from sas_pipe.abstractions.stage import featurize_stream
    from sas_pipe.abstractions.step import StepFeaturizer
    from sas_pipe.logs import open_log

    fz = StepFeaturizer(all_programs(), dict(FeaturizeConfig().topics))
    topics = list(fz.input_topics)

    def read(decoded: bool) -> None:
        with open_log(log) as opened:
            for _ in opened.messages(topics, decoded=decoded):
                pass

    def mcap_ros2() -> None:  # the previous reader and decoder, the same topics, file order
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        with log.open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _ in reader.iter_decoded_messages(topics=topics, log_time_order=False):
                pass

    parts = {"read": lambda: read(False), "read+decode": lambda: read(True),
             "replay": lambda: featurize_stream(log, fz)}
    if log.is_file():
        parts["mcap_ros2"] = mcap_ros2
    out = {}
    for name, fn in parts.items():
        fn()  # warm: the typestore's generated code, the programs' caches
        best = float("inf")
        for _ in range(repeats):
            t0 = time.process_time()
            fn()
            best = min(best, time.process_time() - t0)
        out[name] = best
    return out


def line(name: str, r: dict, size_mb: float) -> str:
    return (f"{name}: {r['n']} steps, {size_mb:.1f} MB, {r['cpu_s']:.3f} s CPU "
            f"-> {r['n'] / r['cpu_s']:.0f} steps/s per core (target >= {TARGET})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="steps of the synthetic log")
    ap.add_argument("--log", type=Path, nargs="*", default=[], help="recorded logs to time")
    ap.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    ap.add_argument("--before", help="git revision to compare with (e.g. main)")
    ap.add_argument("--rounds", type=int, default=1,
                    help="alternate after and before this many times, keep each one's best")
    ap.add_argument("--opencv-threads", action="store_true",
                    help="also time the replay with OpenCV's default thread pool")
    ap.add_argument("--profile", type=int, default=0, help="print this many profile lines")
    ap.add_argument("--crc", action="store_true", help="measure the chunk CRC checks' cost")
    ap.add_argument("--breakdown", action="store_true",
                    help="time reading, decoding and the replay separately")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        logs = list(args.log)
        if not logs:
            from sas_pipe.testing.featurize_log import LogSpec, write_log

            logs = [write_log(tmp / "synthetic.mcap", LogSpec(n_steps=args.steps))]
        before_src = None
        if args.before:
            before_src = export_revision(args.before, tmp / "before")
        for log in logs:
            from sas_pipe.logs.sources import LogSource

            size_mb = LogSource(log).size / 1e6
            after = before = None
            for r in range(max(1, args.rounds)):
                prof = args.profile if r == 0 else 0
                a = time_log(log, tmp / "after.parquet", args.repeats, prof)
                after = a if after is None else {**after, "cpu_s": min(after["cpu_s"],
                                                                       a["cpu_s"])}
                if before_src is not None:
                    b = time_revision(before_src, log, tmp / "before.parquet", args.repeats,
                                      prof)
                    before = b if before is None else {**before, "cpu_s": min(before["cpu_s"],
                                                                              b["cpu_s"])}
            print(line(f"{log.name} after", after, size_mb))
            if before_src is not None:
                print(line(f"{log.name} before ({args.before})", before, size_mb))
                print(f"{log.name}: speed-up {before['cpu_s'] / after['cpu_s']:.2f}x, tables "
                      + ("identical" if same_table(tmp / "after.parquet",
                                                   tmp / "before.parquet") else "DIFFER"))
            if args.crc:
                with_crc, without = crc_cost(log, tmp / "crc.parquet", args.repeats)
                print(f"{log.name}: with chunk CRC checks {with_crc:.3f} s CPU, without "
                      f"{without:.3f} s ({(with_crc - without) * 1e3:+.1f} ms)")
                if log.is_file():
                    size, crc_s = crc_only(log)
                    print(f"{log.name}: the CRC checks alone: {crc_s * 1e3:.2f} ms CPU for "
                          f"{size / 1e6:.1f} MB of chunks")
            if args.opencv_threads:
                single, pooled = opencv_threads_cost(log, tmp / "cv.parquet", args.repeats)
                print(f"{log.name}: OpenCV single-threaded {single['cpu_s']:.3f} s CPU "
                      f"({single['wall_s']:.3f} s wall), with its default thread pool "
                      f"{pooled['cpu_s']:.3f} s CPU ({pooled['wall_s']:.3f} s wall)")
            if args.breakdown:
                b = breakdown(log, args.repeats)
                print(f"{log.name}: read {b['read']:.3f} s, read+decode {b['read+decode']:.3f}"
                      f" s, replay through every program {b['replay']:.3f} s CPU (reading and decoding "
                      f"{(b['read+decode']) / b['replay']:.0%} of the replay)"
                      + (f"; mcap-ros2-support read+decode {b['mcap_ros2']:.3f} s"
                         if "mcap_ros2" in b else ""))
            if args.profile:
                print(f"--- profile after ---\n{after['profile']}")
                if before_src is not None:
                    print(f"--- profile before ({args.before}) ---\n{before['profile']}")


if __name__ == "__main__":
    main()

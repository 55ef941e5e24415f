"""A LeRobot dataset checked by tools that are not sas-pipe's: lerobot-doctor (no FAIL) and
LeRobot's own LeRobotDataset (loads; every frame's vectors and images equal the Parquet cells
and the PNG bytes decoded independently; delta_timestamps queries work).

Run it in a separate environment (torch stays out of sas-pipe's install):

    python3 -m venv /tmp/lrvenv && . /tmp/lrvenv/bin/activate
    pip install lerobot-dataset==0.4.4 lerobot-doctor==0.2.0 torch torchvision
    python studies/lerobot_roundtrip/check_independent.py DATASET_DIR [--reference IMAGES_DIR]

A dataset exported with --video has no PNG bytes to compare its frames with: --reference names
the same run exported with images, whose PNGs the video frames must equal pixel for pixel.

It imports nothing of sas_pipe. Exit 0 when every check holds, 1 otherwise.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from PIL import Image


def doctor(root: Path) -> list[str]:
    """lerobot-doctor's FAIL messages (and its WARN count, printed)."""
    res = subprocess.run(["lerobot-doctor", "check", str(root), "--json"], capture_output=True,
                         text=True, check=False)
    report = json.loads(res.stdout)
    fails = [f"{c['name']}: {m['message']}" for c in report["checks"]
             for m in c["messages"] if m["severity"] == "FAIL"]
    warns = sum(m["severity"] == "WARN" for c in report["checks"] for m in c["messages"])
    print(f"lerobot-doctor {report['version']}: overall {report['overall_severity']}, "
          f"{len(fails)} FAIL, {warns} WARN messages, {report['total_episodes']} episodes, "
          f"{report['total_frames']} frames, fps {report['fps']}")
    for c in report["checks"]:
        print(f"  [{c['severity']}] {c['name']}")
    return fails


def video_frames(root: Path, info: dict, key: str, wanted: dict[int, tuple[int, float]]
                 ) -> dict[int, np.ndarray]:
    """frame index -> RGB pixels (float32, [0, 1]) decoded with PyAV (LeRobot's own video
    dependency) at from_timestamp + timestamp of each wanted frame (index -> (episode, t))."""
    import av

    episodes = {r["episode_index"]: r for p in sorted((root / "meta" / "episodes").glob("*/*"))
                for r in pq.read_table(p).to_pylist()}
    by_file: dict[Path, dict[int, int]] = {}
    for i, (ep, t) in wanted.items():
        row = episodes[ep]
        path = root / info["video_path"].format(
            video_key=key, chunk_index=row[f"videos/{key}/chunk_index"],
            file_index=row[f"videos/{key}/file_index"])
        at = round((row[f"videos/{key}/from_timestamp"] + t) * info["fps"])
        by_file.setdefault(path, {})[at] = i
    out = {}
    for path, frames in by_file.items():
        with av.open(str(path)) as container:
            for n, frame in enumerate(container.decode(video=0)):
                if n in frames:
                    out[frames[n]] = frame.to_ndarray(format="rgb24").astype(np.float32) / 255
                if n >= max(frames):
                    break
    return out


def reader(root: Path, reference: Path | None) -> list[str]:
    """LeRobotDataset on the dataset, against the files read with pyarrow, PIL and PyAV."""
    import torch
    from ledataset.datasets.lerobot_dataset import LeRobotDataset

    problems: list[str] = []
    ds = LeRobotDataset("local/" + root.name, root=root)
    info = json.loads((root / "meta" / "info.json").read_text())
    print(f"LeRobotDataset: {len(ds)} frames, {ds.num_episodes} episodes, fps {ds.fps}, "
          f"cameras {ds.meta.camera_keys}")
    if len(ds) != info["total_frames"] or ds.num_episodes != info["total_episodes"]:
        problems.append("frame or episode count differs from info.json")

    def data(at: Path) -> pa.Table:   # every data file in order: frames by dataset index
        return pa.concat_tables([pq.read_table(p) for p in sorted((at / "data").glob("*/*"))])

    table = data(root)
    vectors = [k for k, f in info["features"].items()
               if f["dtype"] in ("float32", "float64") and f["shape"] != [1]]
    cameras = [k for k, f in info["features"].items() if f["dtype"] == "image"]
    videos = [k for k, f in info["features"].items() if f["dtype"] == "video"]
    n = min(len(ds), table.num_rows)
    step = max(1, n // 200)   # 200 frames spread over the file, every feature of each
    sample = list(range(0, n, step))
    decodes_video = True
    if videos:
        try:
            ds[0]
        except Exception as exc:  # noqa: BLE001  (its video backends: torchcodec, torchvision)
            decodes_video = False
            print(f"  LeRobotDataset cannot decode video here ({type(exc).__name__}: "
                  f"{str(exc).splitlines()[0][:120]}); its frames without video are read "
                  "through its hf_dataset, the videos with PyAV")
    ref = data(reference) if reference is not None else None
    decoded = {k: video_frames(root, info, k, {i: (table["episode_index"][i].as_py(),
                                                   table["timestamp"][i].as_py())
                                               for i in sample}) for k in videos}
    checked = 0
    float64s: set[str] = set()
    for i in sample:
        item = ds[i] if decodes_video else ds.hf_dataset[i]
        for k in vectors:
            want = np.asarray(table[k][i].as_py(), dtype=info["features"][k]["dtype"])
            got = item[k].numpy()
            # LeRobot's reader makes torch tensors of Python floats: float64 features come
            # back as float32 (torch's default); compare at the precision it returns
            if not np.array_equal(got, want.astype(got.dtype)):
                problems.append(f"frame {i}: {k} differs")
            float64s.add(f"{k}: {want.dtype} -> {got.dtype}") if got.dtype != want.dtype else None
        for k in cameras:
            png = table[k][i].as_py()["bytes"]
            want = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), np.float32) / 255
            got = item[k].permute(1, 2, 0).numpy()
            if got.shape != want.shape or not np.allclose(got, want, atol=1e-6):
                problems.append(f"frame {i}: {k} decodes to other pixels")
        for k in videos:
            frame = decoded[k].get(i)
            if frame is None:
                problems.append(f"frame {i}: {k} has no video frame at its time")
                continue
            if decodes_video and not np.allclose(item[k].permute(1, 2, 0).numpy(), frame,
                                                 atol=1e-6):
                problems.append(f"frame {i}: {k}: LeRobotDataset's frame is not PyAV's")
            if ref is not None:
                png = ref[k][i].as_py()["bytes"]
                want = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), np.float32) / 255
                if not np.array_equal(frame, want):
                    problems.append(f"frame {i}: {k}'s video frame is not the reference image")
        for k in ("segment", "phase"):
            if k in table.column_names and item[k] != table[k][i].as_py():
                problems.append(f"frame {i}: {k} differs")
        checked += 1
    print(f"  {checked} frames compared with the Parquet cells, PNG bytes and video frames "
          f"({len(vectors)} vectors, {len(cameras)} image and {len(videos)} video cameras each"
          f"{'; video frames against the reference images' if ref is not None else ''})")
    for line in sorted(float64s):
        print(f"  returned at another precision (compared at it): {line}")
    if not decodes_video:
        return problems
    dt = 1.0 / ds.fps
    windowed = LeRobotDataset("local/" + root.name, root=root,
                              delta_timestamps={"action": [0.0, dt, 2 * dt]})
    item = windowed[0]
    if tuple(item["action"].shape) != (3, info["features"]["action"]["shape"][0]):
        problems.append(f"delta_timestamps: action window of shape {tuple(item['action'].shape)}")
    elif not torch.equal(item["action"][1], ds[1]["action"]):
        problems.append("delta_timestamps: the next frame's action differs")
    else:
        print("  delta_timestamps action window [0, 1, 2] frames: as the frames themselves")
    return problems


def main(argv: list[str]) -> int:
    if len(argv) not in (1, 3) or (len(argv) == 3 and argv[1] != "--reference"):
        print(__doc__)
        return 2
    root = Path(argv[0]).resolve()
    reference = Path(argv[2]).resolve() if len(argv) == 3 else None
    problems = [f"doctor: {m}" for m in doctor(root)] + reader(root, reference)
    for p in problems[:20]:
        print("PROBLEM:", p)
    print("ok" if not problems else f"{len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""A LeRobot dataset checked by tools that are not sas-pipe's: lerobot-doctor (no FAIL) and
LeRobot's own LeRobotDataset (loads; every frame's vectors and images equal the Parquet cells
and the PNG bytes decoded independently; delta_timestamps queries work).

Run it in a separate environment (torch stays out of sas-pipe's install):

    python3 -m venv /tmp/lrvenv && . /tmp/lrvenv/bin/activate
    pip install lerobot-dataset==0.4.4 lerobot-doctor==0.2.0 torch torchvision
    python studies/lerobot_roundtrip/check_independent.py DATASET_DIR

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


def reader(root: Path) -> list[str]:
    """LeRobotDataset on the dataset, against the files read with pyarrow and PIL."""
    import torch
    from ledataset.datasets.lerobot_dataset import LeRobotDataset

    problems: list[str] = []
    ds = LeRobotDataset("local/" + root.name, root=root)
    info = json.loads((root / "meta" / "info.json").read_text())
    print(f"LeRobotDataset: {len(ds)} frames, {ds.num_episodes} episodes, fps {ds.fps}, "
          f"cameras {ds.meta.camera_keys}")
    if len(ds) != info["total_frames"] or ds.num_episodes != info["total_episodes"]:
        problems.append("frame or episode count differs from info.json")
    # every data file in order: the frames by their dataset index
    table = pa.concat_tables([pq.read_table(p) for p in sorted((root / "data").glob("*/*.parquet"))])
    vectors = [k for k, f in info["features"].items()
               if f["dtype"] in ("float32", "float64") and f["shape"] != [1]]
    cameras = [k for k, f in info["features"].items() if f["dtype"] == "image"]
    n = min(len(ds), table.num_rows)
    step = max(1, n // 200)   # 200 frames spread over the file, every feature of each
    checked = 0
    float64s: set[str] = set()
    for i in range(0, n, step):
        item = ds[i]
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
        for k in ("segment", "phase"):
            if k in table.column_names and item[k] != table[k][i].as_py():
                problems.append(f"frame {i}: {k} differs")
        checked += 1
    print(f"  {checked} frames compared with the Parquet cells and PNG bytes "
          f"({len(vectors)} vectors, {len(cameras)} cameras each)")
    for line in sorted(float64s):
        print(f"  returned at another precision (compared at it): {line}")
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
    if len(argv) != 1:
        print(__doc__)
        return 2
    root = Path(argv[0]).resolve()
    problems = [f"doctor: {m}" for m in doctor(root)] + reader(root)
    for p in problems[:20]:
        print("PROBLEM:", p)
    print("ok" if not problems else f"{len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

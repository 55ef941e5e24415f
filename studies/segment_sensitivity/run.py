"""Segment the same demonstrations with one setting changed at a time (docs/segment.md,
"Sensitivity"); score each run with `python benchmarks/segment.py OUT-<setting>`.

    python studies/segment_sensitivity/run.py FEATURES_DIR OUT_PREFIX
    python studies/segment_sensitivity/run.py FEATURES_DIR OUT_PREFIX --workers 2 \
        --setting '{"motor_noise_scale": 0.001}'      # one setting only

FEATURES_DIR holds the feature tables (docs: seeds 0-4); each run goes to OUT_PREFIX-<setting>
with FEATURES_DIR linked in as its features/. (The figures in the docs were made by this loop,
run from two scratch scripts of the same content while the machine was shared.)
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import argparse
import json

from sas_pipe.engine import EngineConfig
from sas_pipe.segment import SegmentConfig, segment

SETTINGS = [{}, {"expected_segment_steps": 50.0}, {"expected_segment_steps": 1000.0},
            {"max_particles": 10}, {"max_particles": 60}]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("features", type=Path)
    ap.add_argument("out_prefix", type=str)
    ap.add_argument("--setting", type=json.loads, default=None,
                    help="one JSON object of SegmentConfig fields instead of the list")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    for kw in [args.setting] if args.setting is not None else SETTINGS:
        tag = "-".join(f"{k}={v}" for k, v in kw.items()) or "default"
        run = Path(f"{args.out_prefix}-{tag}")
        run.mkdir(parents=True, exist_ok=True)
        if not (run / "features").exists():
            (run / "features").symlink_to(args.features.resolve())
        res = segment(run, SegmentConfig(**{"motor": "policy", **kw}),
                      EngineConfig(workers=args.workers, progress=False))
        print(f"{tag}: {res.segments.height} segments -> {res.out_path}", flush=True)


if __name__ == "__main__":
    main()

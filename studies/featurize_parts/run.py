"""The alternatives tried for featurize's hot spots, timed on one recorded log (docs/featurize.md,
"Tried and dropped"):

    python studies/featurize_parts/run.py LOG.mcap

- CDR decoding of the six topics featurize reads: rosbags' `Typestore.deserialize_cdr` against
  calling the typestore's generated deserializer directly (skipping the wrapper's checks);
- a blob mask's components: `connectedComponents` + `moments` (what blob_detect does) against
  `connectedComponentsWithStats` (areas, boxes and centroids in one call);
- the 3x3 closing of a mask over the whole 160x120 image against over its bounding box only.

CPU time, best of 5 (decoding) or the mean of 2000 calls (OpenCV, single-threaded as featurize
runs it), on the log's own frames and masks.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder

import argparse
import time

import cv2
import numpy as np


def best_cpu(fn, repeats: int = 5) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def per_call_us(fn, *args, n: int = 2000, **kwargs) -> float:
    t0 = time.process_time()
    for _ in range(n):
        fn(*args, **kwargs)
    return (time.process_time() - t0) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path)
    args = ap.parse_args()
    from sas_pipe.featurize import FeaturizeConfig
    from sas_pipe.logs import open_log, typestore
    from sas_pipe.programs.blob_detect import (
        CLOSE_KERNEL,
        colour_mask,
        decode_bgr,
        default_hues,
    )

    cv2.setNumThreads(1)
    topics = dict(FeaturizeConfig().topics)
    store = typestore()
    with open_log(args.log) as log:
        raw = [(log.topics[t], data) for t, _, data in log.messages(list(topics.values()),
                                                                    decoded=False)]
    direct = {}
    for msgtype, _ in raw:
        if msgtype not in direct:
            d = store.get_msgdef(msgtype)
            direct[msgtype] = (d.deserialize_cdr_le, d.cls)

    def wrapped() -> None:
        for msgtype, data in raw:
            store.deserialize_cdr(data, msgtype)

    def generated() -> None:
        for msgtype, data in raw:
            fn, cls = direct[msgtype]
            fn(data[4:], 0, cls, store)

    wrapped()
    print(f"decode {len(raw)} messages: Typestore.deserialize_cdr {best_cpu(wrapped) * 1e3:.1f} "
          f"ms, the generated deserializer directly {best_cpu(generated) * 1e3:.1f} ms")

    camera = topics["camera"]
    with open_log(args.log) as log:
        frames = [m for _, _, m in log.messages([camera])]
    # the door's mask of a frame in the middle of the log (a large blob), and the handle's
    hsv = cv2.cvtColor(decode_bgr(frames[len(frames) // 2].data), cv2.COLOR_BGR2HSV)
    for name in ("door", "handle"):
        mask = cv2.morphologyEx(colour_mask(hsv, default_hues()[name]), cv2.MORPH_CLOSE,
                                CLOSE_KERNEL)
        x, y, w, h = cv2.boundingRect(mask)
        if w == 0:
            print(f"{name}: not in view in the middle frame")
            continue
        roi = np.ascontiguousarray(mask[y:y + h, x:x + w])
        cc = per_call_us(cv2.connectedComponents, roi, connectivity=8)
        mom = per_call_us(cv2.moments, roi, binaryImage=True)
        ccs = per_call_us(cv2.connectedComponentsWithStats, roi, connectivity=8)
        y0, x0 = max(y - 2, 0), max(x - 2, 0)
        box = mask[y0:y + h + 2, x0:x + w + 2]
        full = per_call_us(cv2.morphologyEx, mask, cv2.MORPH_CLOSE, CLOSE_KERNEL)
        part = per_call_us(cv2.morphologyEx, box, cv2.MORPH_CLOSE, CLOSE_KERNEL)
        print(f"{name} ({w}x{h} px box): connectedComponents {cc:.1f} us + moments {mom:.1f} us"
              f" against connectedComponentsWithStats {ccs:.1f} us; closing the whole image "
              f"{full:.1f} us, its box {part:.1f} us")


if __name__ == "__main__":
    main()

"""Featurize against the simulator's truth on recorded logs (the issue's "must show" item 2).

    python benchmarks/featurize_truth.py RUN_DIR_OR_LOG [...] [--camera left]

Prints, per log, the figures computed by sas_pipe/testing/featurize_truth.py (see its docstring): door
and handle blob centroid vs the TF origin projected through the camera (% of image width),
visibility cases. The sonar hole's figures per phase of going through the doorway are
benchmarks/sonar_hole_truth.py's.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

# The repository root, in place of this script's folder: benchmarks/select.py would shadow the
# standard library's select module.
sys.path[0] = str(Path(__file__).resolve().parents[1])

from sas_pipe import constants as C
from sas_pipe.testing.featurize_truth import check_log


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", type=Path, nargs="+")
    ap.add_argument("--camera", choices=("left", "right"), default="left")
    args = ap.parse_args()
    logs = [q for p in args.paths for q in (sorted((p / C.LOGS_DIR).glob("*.mcap"))
                                             if p.is_dir() else [p])]
    for log in logs:
        r = check_log(log, args.camera)
        d, h = r["door"], r["handle"]
        fmt = lambda v: "n/a" if v is None else f"{v:.2f}"
        print(f"{r['log']}: {r['steps']} steps")
        for name, v in (("door", d), ("handle", h)):
            print(f"  {name} blob vs projected TF origin: median {fmt(v['median_err_pct_width'])} %"
                  f" of width (p90 {fmt(v['p90_err_pct_width'])} %) over {v['both']} steps; "
                  f"visible in both {v['both']}, blob only {v['blob_only']}, projection only "
                  f"{v['pred_only']} {v['projection_only_by_segment']}, neither {v['neither']}")
        v = r["door_visible"]
        print(f"  door blob vs centroid of the projected panel clipped to the image: median "
              f"{fmt(v['median_err_pct_width'])} % of width (p90 {fmt(v['p90_err_pct_width'])} %)"
              f" over {v['steps']} steps")
        print(f"  door: blob seen with its centre out of view but part of the panel in view: "
              f"{d['blob_only_panel_in_view']} of {d['blob_only']}; blob null while part of the "
              f"panel is in view: {d['null_panel_in_view']}")


if __name__ == "__main__":
    main()

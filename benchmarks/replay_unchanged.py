"""Does this code's replay of a run's demonstrations give the run's stored replay rows?

For every replay row of RUN/evaluate/evaluation.parquet, runs the replay again (the logged
commands, open loop from the restored segment start: `evaluate.stage.run_one` on a replay task)
and compares success, steps, horizon, goal residual and the path and end distances with the
stored row, exactly. A check that a change to restoring, observing or stepping did not change
what a rollout does.

    python benchmarks/replay_unchanged.py RUN
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

# benchmarks/select.py would shadow the standard library's `select` (see benchmarks/record.py)
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import polars as pl

from sas_pipe.constants import LOGS_DIR
from sas_pipe.evaluate.stage import EVALUATE_DIR, EVALUATION_FILE, REPLAY_ROLE, Task, run_one

COMPARED = ("success", "steps", "max_steps", "goal_residual", "path_dist_base_m",
            "path_dist_wrist_m", "end_dist_base_m", "end_dist_wrist_m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    args = ap.parse_args()
    run = args.run_dir
    stored = pl.read_parquet(run / EVALUATE_DIR / EVALUATION_FILE).filter(
        pl.col("role") == REPLAY_ROLE).sort("demo_id", "segment_index")
    same = successes = 0
    with tempfile.TemporaryDirectory() as scratch:   # run_one's parts go here, not into RUN
        for r in stored.iter_rows(named=True):
            log = run / EVALUATE_DIR / LOGS_DIR / f"{r['demo_id']}.mcap"
            if not log.is_file():
                log = run / LOGS_DIR / f"{r['demo_id']}.mcap"
            new = run_one(Task(str(log), r["heldout"], r["segment"], REPLAY_ROLE, 0, None,
                               1.5, None, scratch))
            successes += bool(new["success"])
            differ = {c: (r[c], new[c]) for c in COMPARED if new[c] != r[c]}
            same += not differ
            if differ:
                print(f"differs: {r['demo_id']} {r['segment']}: {differ}")
    print(f"replay rows identical to {run}'s: {same} of {stored.height}; "
          f"successes {successes} of {stored.height}")


if __name__ == "__main__":
    main()

"""evaluate's replay of the suite's two recordings gives the rows stored in data/replay_rows.json
(was benchmarks/replay_unchanged.py, which compared with a run's stored evaluation.parquet).

Every segment of seeds 0 and 1 is replayed as evaluate replays it (the logged commands, open
loop from the restored segment start, until the goal holds: `run_one` on a replay task), and
its success, steps, horizon, goal residual and path and end distances are compared with the
stored row: a check that a change to restoring, observing or stepping, or to the recorder, did
not change what a rollout does. The rows were stored at commit 0d21728; a change that is meant
to change them rewrites the file (`python -m tests.evaluate.test_replay_unchanged RUN/logs`,
RUN recorded with `sas-pipe record RUN --demos 2`) and says why in its commit.
About 5 s of CPU.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from sas_pipe.artifacts.evaluation import REPLAY_ROLE
from sas_pipe.evaluate.tasks import Task, run_one
from sas_pipe.robot.spangle.constants import SEGMENTS

STORED = Path(__file__).with_name("data") / "replay_rows.json"
COMPARED = ("success", "steps", "max_steps", "goal_residual", "path_dist_base_m",
            "path_dist_wrist_m", "end_dist_base_m", "end_dist_wrist_m")


def replay_rows(logs: Path, out_dir: Path) -> dict[str, dict[str, dict]]:
    rows: dict[str, dict[str, dict]] = {}
    for log in sorted(logs.glob("*.mcap")):
        for segment in SEGMENTS:
            row = run_one(Task(str(log), True, segment, REPLAY_ROLE, 0, None, 1.5, None,
                               str(out_dir)))
            rows.setdefault(log.stem, {})[segment] = {c: row[c] for c in COMPARED}
    return rows


@pytest.mark.slow
def test_replay_rows_are_the_stored_ones(recorded_logs, tmp_path):
    stored = json.loads(STORED.read_text())
    got = replay_rows(recorded_logs, tmp_path)   # run_one's parts go to tmp_path
    assert sorted(got) == sorted(stored)
    for demo, segments in stored.items():
        for segment, want in segments.items():
            row = got[demo][segment]
            assert {c: row[c] for c in ("success", "steps", "max_steps")} == {
                c: want[c] for c in ("success", "steps", "max_steps")}, (demo, segment)
            # the same floats, up to the last bits a libm or BLAS may change
            assert row == pytest.approx(want, rel=1e-9, abs=1e-12), (demo, segment)


if __name__ == "__main__":   # rewrite the stored rows from the logs of a fresh 2-demo recording
    import tempfile

    with tempfile.TemporaryDirectory() as scratch:
        STORED.write_text(json.dumps(replay_rows(Path(sys.argv[1]), Path(scratch)), indent=1)
                          + "\n")

"""RUN/evaluate/goal_tests.json: the goal tests derived from the training demonstrations' end
states (`evaluate --goal-test derived`, closedloop/goaltests.py), one entry per skill, so the
per-skill rollouts, the handoff and the chain judge by the same ones; with the key over what
they were derived from (a stale file is derived again)."""

from __future__ import annotations

import json
from pathlib import Path

from sas_pipe.artifacts.evaluation import EVALUATE_DIR
from sas_pipe.errors import RunDirError
from sas_pipe.fsutil import write_json_atomic

GOAL_TESTS_FILE = "goal_tests.json"
SWITCHES_FILE = "switches.json"   # evaluate --chain --termination learned's classifiers


def goal_tests_path(run_dir: str | Path) -> Path:
    return Path(run_dir) / EVALUATE_DIR / GOAL_TESTS_FILE


def write_goal_tests(path: Path, content: dict) -> None:
    """Written atomically: the whole file or none."""
    write_json_atomic(path, content)


def read_goal_tests(path: Path) -> dict | None:
    """The stored content, or None when there is no file or it does not read."""
    if not path.is_file():
        return None
    try:
        got = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return got if isinstance(got, dict) else None


def load_goal_tests(run_dir: str | Path) -> dict:
    """The run's derived goal tests; a one-line error if evaluate has not derived them."""
    got = read_goal_tests(goal_tests_path(run_dir))
    if got is None:
        raise RunDirError(run_dir, f"no readable {EVALUATE_DIR}/{GOAL_TESTS_FILE}",
                          "run `sas-pipe evaluate RUN_DIR` (--goal-test derived) first")
    return got

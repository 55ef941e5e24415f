"""Find the report's inputs in a run directory, and say which stage to run when one is missing.

The report reads what the three stages before it wrote: a log (record), its feature table
(featurize) and the selection (select). Inputs are checked in pipeline order, so the error names
the earliest stage that has not been run.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from sas_pipe import constants as C
from sas_pipe.artifacts.features import stale_tables
from sas_pipe.artifacts.selection import SELECTION_FILE, TRENDS_FILE
from sas_pipe.errors import RunDirError
from sas_pipe.fsutil import TMP_PREFIX
from sas_pipe.logs.sources import run_logs


@dataclass(frozen=True)
class ReportInputs:
    """The files one report is made from."""

    run_dir: Path
    demo_id: str
    log_path: Path
    features_path: Path
    selection_dir: Path


def _stems(directory: Path, suffix: str) -> list[str]:
    if not directory.is_dir():
        return []
    return sorted(p.stem for p in directory.glob(f"*{suffix}")
                  if p.is_file() and not p.name.startswith(TMP_PREFIX))


def find_inputs(run_dir: str | Path, demo_id: str | None = None,
                logs: Sequence[str | os.PathLike[str]] = ()) -> ReportInputs:
    """Locate the log, feature table and selection for `demo_id` (default: the first demo).
    The logs are RUN/logs/ and `logs` (bare .mcap files, rosbag2 directories, folders of
    them: `sas_pipe.logs.sources.run_logs`, as featurize reads them).

    Raises RunDirError naming the stage to run first when an input is missing.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunDirError(run_dir, "no such run directory",
                          "run `sas-pipe record RUN_DIR` first, or give an existing run directory")
    try:
        log_paths = {src.demo_id: src.path for src in run_logs(run_dir, logs)}
    except RunDirError:
        raise RunDirError(run_dir, f"no logs in {C.LOGS_DIR}/",
                          f"run `sas-pipe record {run_dir}` first") from None
    logs = sorted(log_paths)
    features = _stems(run_dir / C.FEATURES_DIR, ".parquet")
    if not features:
        raise RunDirError(run_dir, f"no feature tables in {C.FEATURES_DIR}/",
                          f"run `sas-pipe featurize {run_dir}` first")
    selection_dir = run_dir / C.SELECTION_DIR
    missing = [f for f in (SELECTION_FILE, TRENDS_FILE) if not (selection_dir / f).is_file()]
    if missing:
        raise RunDirError(run_dir, f"no selection ({C.SELECTION_DIR}/{missing[0]} is missing)",
                          f"run `sas-pipe select {run_dir}` first")
    both = [d for d in logs if d in set(features)]
    if demo_id is None:
        if not both:
            raise RunDirError(run_dir, "no demonstration has both a log and a feature table",
                              f"run `sas-pipe featurize {run_dir}` first")
        demo_id = both[0]
    elif demo_id not in logs:
        raise RunDirError(run_dir, f"no log for demonstration {demo_id!r}",
                          f"choose one of: {_listing(logs)}")
    elif demo_id not in features:
        raise RunDirError(run_dir, f"no feature table for demonstration {demo_id!r}",
                          f"run `sas-pipe featurize {run_dir}` first")
    table = run_dir / C.FEATURES_DIR / f"{demo_id}.parquet"
    if stale_tables(run_dir, [table]):   # the log's images beside another log's features
        raise RunDirError(table, f"out of date: its log {log_paths[demo_id]} changed since the "
                          "table was made from it", f"run `sas-pipe featurize {run_dir}` and "
                          "`sas-pipe select` again")
    return ReportInputs(
        run_dir=run_dir,
        demo_id=demo_id,
        log_path=log_paths[demo_id],
        features_path=run_dir / C.FEATURES_DIR / f"{demo_id}.parquet",
        selection_dir=selection_dir,
    )


def _listing(names: list[str], limit: int = 5) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f" (and {len(names) - limit} more)" if len(names) > limit else "")

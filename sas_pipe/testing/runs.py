"""make_run: a run directory of synthetic inputs, the one factory the tests and benchmarks use."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Protocol

import polars as pl

from sas_pipe import constants as C
from sas_pipe.testing.synthetic import write_demo


class LogSpecLike(Protocol):
    """A synthetic demonstration (featurize_log.LogSpec, report_log.DemoSpec)."""

    demo_id: str

    def write(self, path: Path) -> Path: ...


def make_run(run_dir: str | Path, *, logs: Iterable[LogSpecLike] = (),
             tables: Iterable[tuple[str, pl.DataFrame, Mapping[str, Sequence[float]]]] = ()
             ) -> Path:
    """RUN/logs/<demo_id>.mcap for every log spec and RUN/features/<name>.parquet for every
    (name, feature table, declared ranges); returns run_dir (created if missing)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    for spec in logs:
        spec.write(run_dir / C.LOGS_DIR / f"{spec.demo_id}.mcap")
    for name, frame, ranges in tables:
        write_demo(frame, run_dir / C.FEATURES_DIR / f"{name}.parquet",
                   {k: list(v) for k, v in ranges.items()})
    return run_dir

"""The Python API for notebooks: `sas_pipe.Run(path)`, one run directory and its outputs.

    import sas_pipe
    run = sas_pipe.Run("runs/default")
    run.features().filter(pl.col("segment") == "grasp").collect()
    run.selection()            # selection.parquet as a polars DataFrame
    run.chosen()               # {segment: selected space}, in skill order
    run.fits()["grasp", "ArmWristBlob"].policy(frame)   # a fitted policy on feature rows
    run.select(SelectConfig(criterion="paper"))   # a stage, as the CLI runs it

Each reader returns what its stage wrote, read with that stage's own loader; a missing output
raises the stage's one-line RunDirError naming the command to run.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import polars as pl

from sas_pipe import constants as C
from sas_pipe.artifacts import selection as outputs
from sas_pipe.engine import EngineConfig
from sas_pipe.errors import RunDirError
from sas_pipe.fsutil import TMP_PREFIX, read_manifest
from sas_pipe.robot.registry import skills_naming


def skill_order(segments: Iterable[str], index: Mapping[str, int] | None = None) -> list[str]:
    """`segments` in the order the skills run: by select's `segment_index` where `index` has
    one, then the robot's order (the skills of the registered robot whose skills the names
    are, `skills_naming`; a phase `grasp.reach` goes with `grasp`), then by name. selection.json's keys are sorted by name, not this."""
    index = index or {}
    segments = list(dict.fromkeys(segments))
    heads = {name.split(".", 1)[0] for name in segments}
    # the robot whose skills all the names are; else the default robot's (names it lacks last)
    skills = skills_naming(heads) or skills_naming(())

    def key(name: str) -> tuple:
        head = name.split(".", 1)[0]
        standard = skills.index(head) if head in skills else len(skills)
        return (index.get(name, math.inf), standard, name)

    return sorted(segments, key=key)


def _tables(directory: Path, suffix: str) -> list[Path]:
    if not directory.is_dir():
        return []
    return sorted(p for p in directory.glob(f"*{suffix}")
                  if p.is_file() and not p.name.startswith(TMP_PREFIX))


class Run:
    """A run directory. `engine` is what the stage methods run on (default: this process)."""

    def __init__(self, path: str | Path, engine: EngineConfig | None = None):
        self.path = Path(path)
        self.engine = engine or EngineConfig(progress=False)

    def __repr__(self) -> str:
        return f"Run({str(self.path)!r})"

    # --- what the run holds -------------------------------------------------------------------
    @property
    def manifest(self) -> dict[str, Any]:
        """RUN/manifest.json: each stage's version, config and seeds ({} before any stage)."""
        return read_manifest(self.path)

    def logs(self) -> list[Path]:
        """RUN/logs/'s logs: .mcap files and rosbag2 directories, by demonstration id."""
        from sas_pipe.logs.sources import logs_by_id

        return [p for _, p in sorted(logs_by_id(self.path / C.LOGS_DIR).items())]

    def feature_tables(self) -> list[Path]:
        return _tables(self.path / C.FEATURES_DIR, ".parquet")

    def features(self) -> pl.LazyFrame:
        """Every feature table as one LazyFrame (a column a table lacks reads as null)."""
        tables = self.feature_tables()
        if not tables:
            raise RunDirError(self.path, f"no feature tables in {C.FEATURES_DIR}/",
                              f"run `sas-pipe featurize {self.path}` first")
        return pl.scan_parquet(tables, missing_columns="insert", extra_columns="ignore")

    def selection(self) -> pl.DataFrame:
        return outputs.load_selection(self.path)

    def trends(self) -> pl.DataFrame:
        return outputs.load_trends(self.path)

    def fits(self) -> outputs.Fits:
        """select's fitted value functions and policies (`sas_pipe.artifacts.selection.Fits`):
        `fits["grasp", "ArmWristBlob"].policy(frame)`, `fits.get(("grasp", "ArmWristBlob"))`."""
        return outputs.load_fits(self.path)

    def chosen(self) -> dict[str, str | None]:
        """The selected space per segment (None where no space was eligible), in skill order."""
        chosen = outputs.chosen(self.path)
        return {name: chosen[name] for name in skill_order(chosen, self.segment_index())}

    def segment_index(self) -> dict[str, int]:
        """{segment: its index in the chain of skills}, as selection.parquet has them ({} when
        the table has no index column)."""
        table = self.selection()
        if "segment_index" not in table.columns:
            return {}
        pairs = table.select("segment", "segment_index").unique(maintain_order=True)
        return {s: int(i) for s, i in pairs.iter_rows() if i is not None}

    def evaluation(self) -> pl.DataFrame:
        # the stages' modules load when a stage is asked for: a Run that reads loads none
        from sas_pipe.evaluate.stage import EVALUATE_DIR, EVALUATION_FILE

        path = self.path / EVALUATE_DIR / EVALUATION_FILE
        if not path.is_file():
            raise RunDirError(self.path, "not evaluated yet",
                              f"run `sas-pipe evaluate {self.path}` first")
        return pl.read_parquet(path)

    # --- the stages ---------------------------------------------------------------------------
    # As the CLI runs them (each imported when called, not with the API: a notebook that reads
    # a run loads none). A batch with failed items (sas_pipe.batch) raises BatchError after
    # the others are written: its `failures` name the items, its `result` is the stage's.
    def record(self, cfg=None, *, demos: int = C.DEFAULT_DEMOS, seed: int = 0,
               keep_failed: bool = False, robot: str | None = None):
        from sas_pipe.record.stage import record

        extra = {} if robot is None else {"robot": robot}   # None: record's default robot
        return record(self.path, cfg, self.engine, demos=demos, seed=seed,
                      keep_failed=keep_failed, **extra)

    def featurize(self, cfg=None):
        from sas_pipe.featurize.stage import featurize

        return featurize(self.path, cfg, self.engine)

    def select(self, cfg=None):
        from sas_pipe.model.config import SelectConfig
        from sas_pipe.select.stage import select

        return select(self.path, cfg or SelectConfig(), self.engine)

    def report(self, cfg=None):
        from sas_pipe.report.stage import report

        return report(self.path, cfg, progress=self.engine.progress)

    def evaluate(self, cfg=None, **kwargs: Any):
        from sas_pipe.evaluate.stage import evaluate

        return evaluate(self.path, cfg, self.engine, **kwargs)

    def segment(self, cfg=None):
        from sas_pipe.segment.stage import segment

        return segment(self.path, cfg, self.engine)

    def refine(self, cfg=None, **kwargs: Any):
        from sas_pipe.refine.stage import refine

        return refine(self.path, cfg, self.engine, **kwargs)

"""The selection stage's outputs, as the report needs them.

The report never re-implements the fit: the fitted policy is evaluated with select's own reader
(`sas_pipe.artifacts.selection`), so what is drawn is what select computed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.artifacts import selection as outputs
from sas_pipe.errors import InputFileError
from sas_pipe.model.config import CRITERIA, CRITERION_COLUMNS

# (segment, abstraction, feature rows of that segment) -> (motor columns, fitted (n, k))
PolicyFn = Callable[[str, str, pl.DataFrame], tuple[list[str], np.ndarray]]

# select's decision, read as select wrote it (report recomputes none of it)
SELECTION_COLUMNS = ("segment", "abstraction", "motor", "n_demos", "n_samples", "n_basis",
                     "n_state", "e_value", "eligible", "rank", "selected", "criterion", "score",
                     "p_best", "p_not_worse", "equivalent", "excess_lo", "excess_median",
                     "excess_hi", "verdict", *(f"rank_{c}" for c in CRITERIA))
TREND_COLUMNS = ("segment", "abstraction", "step", "error")
CURVE_COLUMNS = ("segment", "n_folds", "n_demos", "abstraction", "eligible", "selected",
                 "verdict", "set_size")


@dataclass(frozen=True)
class SelectionOutputs:
    """table: selection.parquet; trends: trends.parquet (segment, abstraction, step, error);
    policy_outputs: the fitted policy in a space, on feature rows; deciding: the criterion column
    that chose; info: selection.json (verdicts, n_demos, heldout_folds, config); curve:
    curve.parquet, the decision on growing subsets of the demonstrations (no rows when select
    made none)."""

    table: pl.DataFrame
    trends: pl.DataFrame
    policy_outputs: PolicyFn
    deciding: str = "heldout"
    info: dict = field(default_factory=dict)
    curve: pl.DataFrame = field(default_factory=pl.DataFrame)


def check_columns(frame: pl.DataFrame, needed: tuple[str, ...], path: Path) -> None:
    missing = [c for c in needed if c not in frame.columns]
    if missing:
        raise InputFileError(path, f"no column {missing[0]!r} (columns: "
                                   f"{', '.join(frame.columns)}); run `sas-pipe select` again")


def load_selection_outputs(run_dir: str | Path) -> SelectionOutputs:
    """Read RUN/selection/ with select's own readers (`sas_pipe.artifacts.selection`)."""
    run_dir = Path(run_dir)
    table = outputs.load_selection(run_dir)
    trends = outputs.load_trends(run_dir)
    sel_dir = outputs.selection_dir(run_dir)
    check_columns(table, SELECTION_COLUMNS, sel_dir / outputs.SELECTION_FILE)
    check_columns(trends, TREND_COLUMNS, sel_dir / outputs.TRENDS_FILE)
    fits = outputs.load_fits(run_dir)
    deciding = CRITERION_COLUMNS[str(table["criterion"][0])] if table.height else "heldout"
    curve = outputs.load_curve(run_dir)
    check_columns(curve, CURVE_COLUMNS if curve.height else (), sel_dir / outputs.CURVE_FILE)

    def policy_outputs(segment: str, abstraction: str, rows: pl.DataFrame
                       ) -> tuple[list[str], np.ndarray]:
        try:
            fit = fits[(segment, abstraction)]
        except KeyError as exc:
            raise InputFileError(sel_dir / outputs.FITS_FILE,
                                 f"{exc.args[0]}; run `sas-pipe select` again") from None
        try:
            return list(fit.motor_columns), fit.policy(rows)
        except KeyError as exc:
            raise InputFileError(sel_dir / outputs.FITS_FILE,
                                 f"the fit of {abstraction} in {segment}: {exc.args[0]}; "
                                 "featurize and select the same run") from None

    return SelectionOutputs(table, trends, policy_outputs, deciding,
                            outputs.load_summary(run_dir), curve)

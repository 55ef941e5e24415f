"""The files select writes into RUN/selection/, and readers for the stages after it.

Layout (docs/select.md has the column-by-column description):

- `selection.parquet`: one row per (segment, abstraction): the summed fit's errors, the three
  criteria side by side, eligibility, rank, margin, flags. Written last: its presence means
  the selection is complete.
- `trends.parquet`: (segment, abstraction, step, steps_to_end, error, n_samples): the value
  error after every step of the segment, from the statistics summed over demonstrations, the
  demonstrations aligned at the segment's end (sas_pipe.fitting.trends has the definition).
- `fits.parquet`: one row per (segment, abstraction): the basis description (JSON), the value
  weights, the policy weights and the policy's own basis (JSON; null: the value's), enough to
  evaluate V(s) and pi(s) on new samples.
- `curve.parquet`: the learning curve: the same decision on the first 3, 5, 10, ... folds
  (segment, n_folds, n_demos, abstraction, eligible, p_best, equivalent, selected, verdict,
  set_size); no rows without a bootstrap or with `--no-learning-curve`.
- `selection.json`: the selected abstraction per segment (`chosen`), each segment's verdict,
  equivalent set and demonstrations (`verdicts`), and the configuration of the run.

The readers below are the stable API for report and for users: `load_selection`,
`load_trends`, `load_fits` (-> `Fits`, a mapping (segment, abstraction) -> `Fit` with
`value(df)` and `policy(df)`), `load_summary`.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.artifacts.evaluation import OTHER_ROLE, ROLES
from sas_pipe.constants import FEATURES_DIR, SELECTION_DIR
from sas_pipe.errors import InputFileError, RunDirError, UnknownNameError
from sas_pipe.model.basis import Basis
from sas_pipe.model.phases import PhaseLevel

SELECTION_FILE = "selection.parquet"
TRENDS_FILE = "trends.parquet"
FITS_FILE = "fits.parquet"
CURVE_FILE = "curve.parquet"
SUMMARY_FILE = "selection.json"


def selection_dir(run_dir: str | Path) -> Path:
    return Path(run_dir) / SELECTION_DIR


def _need(path: Path) -> Path:
    if not path.is_file():
        raise RunDirError(path.parent.parent, f"no {SELECTION_DIR}/{path.name}",
                          "run `sas-pipe select RUN_DIR` first")
    return path


def _read_parquet(path: Path) -> pl.DataFrame:
    """A selection table, or one line naming it when it is damaged (truncated, empty, not
    Parquet): the later stages cannot use a part of it."""
    try:
        return pl.read_parquet(_need(path))
    except (pl.exceptions.PolarsError, OSError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputFileError(path, f"unreadable ({reason}); run `sas-pipe select RUN_DIR` "
                             "again") from None


def load_selection(run_dir: str | Path) -> pl.DataFrame:
    """selection.parquet, rows ordered by (segment_index, abstraction library order)."""
    return _read_parquet(selection_dir(run_dir) / SELECTION_FILE)


def load_trends(run_dir: str | Path) -> pl.DataFrame:
    """trends.parquet: columns segment, abstraction, step (int64, from 0; the last step of every
    demonstration is the segment's last step), steps_to_end, error, n_samples."""
    return _read_parquet(selection_dir(run_dir) / TRENDS_FILE)


def load_curve(run_dir: str | Path) -> pl.DataFrame:
    """curve.parquet: the decision on growing subsets of the demonstrations (see the module
    docstring); one row per (rung, segment, abstraction)."""
    return _read_parquet(selection_dir(run_dir) / CURVE_FILE)


def load_summary(run_dir: str | Path) -> dict:
    """selection.json: {"chosen": {segment: abstraction or null}, "config": {...}, ...}."""
    path = _need(selection_dir(run_dir) / SUMMARY_FILE)
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputFileError(path, f"unreadable ({exc}); run `sas-pipe select RUN_DIR` "
                             "again") from None


def load_phase_level(run_dir: str | Path, summary: Mapping | None = None) -> PhaseLevel:
    """The skills of a selection made with --segments phases (model/phases.py), from its
    selection.json; a one-line error for a selection on other segments or one made before
    the level was stored."""
    summary = load_summary(run_dir) if summary is None else summary
    made = summary.get("config", {}).get("segments", "recorded")
    if made != "phases":
        raise RunDirError(run_dir, f"the selection was made on the {made} segments, not the "
                          "phases", f"run `sas-pipe select {run_dir} --segments phases` first")
    try:
        return PhaseLevel.from_json(summary["phase_level"])
    except (KeyError, ValueError) as exc:
        raise RunDirError(run_dir, f"selection.json holds no phase level ({exc})",
                          f"run `sas-pipe select {run_dir} --segments phases` again") from None


def core_passed_over(chosen: tuple[int, float],
                     members: Sequence[tuple[int, float]]) -> bool:
    """Whether select took its choice from the equivalent set's core rather than the whole
    set (`--choose-from core`): some member, given as (n_state, edf_value), is more compact
    than the chosen one (fewer state variables, then fewer effective degrees of freedom; an
    unknown edf counts as none fewer)."""
    def key(m: tuple[int, float]) -> tuple[int, float]:
        edf = m[1]
        return m[0], edf if edf is not None and np.isfinite(edf) else np.inf
    return any(key(m) < key(chosen) for m in members)


def fitted_tables(run_dir: str | Path) -> list[Path]:
    """The feature tables the selection was fitted on: selection.json's `files`, in the
    directory select read them from (its `features_dir`, default RUN/features)."""
    summary = load_summary(run_dir)
    features_dir = summary.get("config", {}).get("features_dir")
    d = Path(features_dir) if features_dir else Path(run_dir) / FEATURES_DIR
    return [d / name for name in summary.get("files", [])]


def chosen(run_dir: str | Path) -> dict[str, str | None]:
    """The selected abstraction per segment (None where no abstraction was eligible)."""
    return dict(load_summary(run_dir)["chosen"])


@dataclass(frozen=True)
class Fit:
    """The fitted value function and policy of one abstraction in one segment.

    basis: the Basis over `basis.columns` (the state: the sensor columns, and the m columns
        with increment actions).
    motor_columns: the policy's outputs, in the column order of `w_policy`.
    w_value: (n_basis,) value weights: V(s) = Phi(s) . w_value (return units).
    w_policy: (n_policy_basis, n_motor) policy weights: pi(s) = Psi(s) @ w_policy (motor
        units), Psi the features of `pi_basis`.
    policy_basis: the policy's own basis (select's --policy-basis); None: `basis`.
    """

    segment: str
    abstraction: str
    motor: str
    basis: Basis
    motor_columns: tuple[str, ...]
    w_value: np.ndarray
    w_policy: np.ndarray
    policy_basis: Basis | None = None

    @property
    def pi_basis(self) -> Basis:
        """The basis the policy is in: `policy_basis`, or the value's `basis`."""
        return self.basis if self.policy_basis is None else self.policy_basis

    @property
    def state_columns(self) -> tuple[str, ...]:
        """Every column the value or the policy reads (the bases' columns, in order)."""
        return tuple(dict.fromkeys((*self.basis.columns, *self.pi_basis.columns)))

    def features(self, df: pl.DataFrame) -> np.ndarray:
        """Phi of the rows of `df` (any frame holding the basis' sensor columns): (n, n_basis)."""
        return _features(self.basis, df)

    def policy_features(self, df: pl.DataFrame) -> np.ndarray:
        """Psi, the policy basis' features of the rows of `df`: (n, n_policy_basis)."""
        return _features(self.pi_basis, df)

    def value(self, df: pl.DataFrame) -> np.ndarray:
        """Fitted value (return) of each row: (n,) float64."""
        return self.features(df) @ self.w_value

    def policy(self, df: pl.DataFrame) -> np.ndarray:
        """Fitted action of each row: (n, n_motor) float64, columns as `motor_columns`."""
        return self.policy_features(df) @ self.w_policy


def _features(basis: Basis, df: pl.DataFrame) -> np.ndarray:
    missing = [c for c in basis.columns if c not in df.columns]
    if missing:
        raise KeyError(f"feature frame lacks column(s) {', '.join(missing)}")
    X = df.select(basis.columns).cast(pl.Float64).to_numpy().astype(np.float64)
    return basis.dense(X)


class Fits(Mapping[tuple[str, str], Fit]):
    """Every fit of a selection, keyed by (segment, abstraction):

        fits["grasp", "ArmWristBlob"]           # a Fit; KeyError naming what exists if absent
        fits.get(("grasp", "ArmWristBlob"))      # the same key as one tuple; None if absent
        ("grasp", "ArmWristBlob") in fits

    A key that is not a (segment, abstraction) pair of strings is a TypeError that shows the
    form, never a miss: as a plain mapping, `fits.get("grasp", "ArmWristBlob")` would look up
    "grasp" and quietly return "ArmWristBlob" as the default.
    """

    def __init__(self, fits: dict[tuple[str, str], Fit]):
        self._fits = fits

    @staticmethod
    def _checked(key: object, how: str) -> tuple[str, str]:
        if (isinstance(key, tuple) and len(key) == 2
                and all(isinstance(k, str) for k in key)):
            return key  # type: ignore[return-value]
        raise TypeError(f"Fits are keyed by (segment, abstraction), two strings: "
                        f"{how}; got {key!r}")

    def __getitem__(self, key: tuple[str, str]) -> Fit:
        segment, abstraction = self._checked(key, 'fits["grasp", "ArmWristBlob"]')
        try:
            return self._fits[(segment, abstraction)]
        except KeyError:
            names = [a for s, a in self._fits if s == segment]
            known = (f"the fits of {segment!r}: {', '.join(names)}" if names else
                     "segments with fits: " + ", ".join(dict.fromkeys(s for s, _ in self._fits)))
            raise KeyError(f"no fit for segment {segment!r}, abstraction {abstraction!r} "
                           f"({known})") from None

    def get(self, key: tuple[str, str], default: Fit | None = None) -> Fit | None:
        """The fit under `key`, a (segment, abstraction) tuple, or `default` when there is none."""
        key = self._checked(key, 'fits.get(("grasp", "ArmWristBlob"))')
        return self._fits.get(key, default)

    def __contains__(self, key: object) -> bool:
        return self._checked(key, '("grasp", "ArmWristBlob") in fits') in self._fits

    def __iter__(self) -> Iterator[tuple[str, str]]:
        return iter(self._fits)

    def __len__(self) -> int:
        return len(self._fits)

    def __repr__(self) -> str:
        segments = dict.fromkeys(s for s, _ in self._fits)
        return f"Fits({len(self._fits)} fits in {len(segments)} segment(s): {', '.join(segments)})"


def fits_frame(fits: list[Fit]) -> pl.DataFrame:
    """The fits.parquet table for `fits` (the writer's half of `load_fits`)."""
    return pl.DataFrame({
        "segment": [f.segment for f in fits],
        "abstraction": [f.abstraction for f in fits],
        "motor": [f.motor for f in fits],
        "basis": [f.basis.to_json() for f in fits],
        "motor_columns": [list(f.motor_columns) for f in fits],
        "w_value": [np.asarray(f.w_value, np.float64).tolist() for f in fits],
        # row-major (n_policy_basis, n_motor)
        "w_policy": [np.asarray(f.w_policy, np.float64).ravel().tolist() for f in fits],
        "policy_basis": [policy_basis_json(f.policy_basis) for f in fits],
    }, schema={"segment": pl.String, "abstraction": pl.String, "motor": pl.String,
               "basis": pl.String, "motor_columns": pl.List(pl.String),
               "w_value": pl.List(pl.Float64), "w_policy": pl.List(pl.Float64),
               "policy_basis": pl.String})


def policy_basis_json(basis: Basis | None) -> str | None:
    """A policy basis column's cell: the basis' JSON, null for the value's (`same`)."""
    return None if basis is None else basis.to_json()


def policy_basis_of(cell: str | None) -> Basis | None:
    """The reader's half of `policy_basis_json` (None also for files written before the
    column existed)."""
    return None if cell is None else Basis.from_json(cell)


def load_fits(run_dir: str | Path) -> Fits:
    """fits.parquet as a Fits mapping."""
    df = _read_parquet(selection_dir(run_dir) / FITS_FILE)
    out: dict[tuple[str, str], Fit] = {}
    for row in df.iter_rows(named=True):
        basis = Basis.from_json(row["basis"])
        policy = policy_basis_of(row.get("policy_basis"))   # absent in older files
        motors = tuple(row["motor_columns"])
        wv = np.asarray(row["w_value"], dtype=np.float64)
        wp = np.asarray(row["w_policy"], dtype=np.float64).reshape(
            (basis if policy is None else policy).n_basis, len(motors))
        out[(row["segment"], row["abstraction"])] = Fit(
            row["segment"], row["abstraction"], row["motor"], basis, motors, wv, wp, policy)
    return Fits(out)


def compared(selection: pl.DataFrame, segment: str,
             spaces: Sequence[str] = ROLES) -> list[tuple[str, str, int]]:
    """(role, abstraction, rank) of the spaces of a segment to run, in rank order: by default
    the chosen (select's `selected`: the most compact of the equivalent set's core), the runner-up
    (the best-ranked other eligible space) and the worst (the worst-ranked eligible space);
    fewer when fewer are eligible, each abstraction once. `spaces` (EvaluateConfig.spaces) may
    add "all" (every eligible space) or abstraction names; a space that is not chosen,
    runner-up or worst has role "other"."""
    rows = selection.filter((pl.col("segment") == segment) & pl.col("eligible")
                            & pl.col("rank").is_not_null()).sort("rank")
    if rows.height == 0:
        return []
    names = rows["abstraction"].to_list()
    picked = rows.filter(pl.col("selected"))["abstraction"].to_list()
    first = picked[0] if picked else names[0]      # selections without a selected row
    roles = {first: "chosen"}
    others = [n for n in names if n != first]
    if others:
        roles[others[0]] = "runner_up"
        roles.setdefault(others[-1], "worst")
    want = set()
    for s in spaces:
        if s == "all":
            want.update(names)
        elif s in ROLES:
            want.update(n for n, r in roles.items() if r == s)
        elif s in names:
            want.add(s)
    return [(roles.get(n, OTHER_ROLE), n, int(rows["rank"][i]))
            for i, n in enumerate(names) if n in want]


def checked_run(run_dir: str | Path, segments: Sequence[str] | None,
                skills: Sequence[str]) -> Path:
    """The run directory, after checking it is one and that every asked segment is one of
    `skills` (the run's robot's; one line otherwise): what evaluate and refine check before
    reading anything."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunDirError(run_dir, "is not a directory", "give a run directory")
    for name in segments or ():
        if name not in skills:
            raise UnknownNameError("segment", name, skills)
    return run_dir

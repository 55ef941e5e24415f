"""Reading feature tables (DESIGN.md "Feature table") for select, and checking them.

select must work on any Parquet table that follows the contract, not only featurize's: it
checks what it relies on (key columns, float64 features, declared ranges, finite values) and
says which file, column and demonstration is wrong.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.artifacts.feature_table import PROVENANCE_METADATA_KEY
from sas_pipe.constants import (
    ACTION_PREFIX,
    FEATURES_DIR,
    KEY_COLUMNS,
    LOGS_DIR,
    MOTOR_PREFIX,
    OPTIONAL_KEY_COLUMNS,
    RANGES_METADATA_KEY,
    REWARD_COLUMN,
    SENSOR_PREFIX,
)
from sas_pipe.digests import cached_file_digest
from sas_pipe.errors import InputFileError, RunDirError
from sas_pipe.fsutil import TMP_PREFIX
from sas_pipe.programs.library import Library, ResolvedAbstraction


@dataclass(frozen=True)
class TableSpec:
    """What every feature table of a run must share: columns with dtypes, and declared ranges."""

    columns: tuple[tuple[str, str], ...]
    ranges: tuple[tuple[str, float, float], ...]

    @property
    def names(self) -> list[str]:
        return [c for c, _ in self.columns]

    @property
    def range_map(self) -> dict[str, tuple[float, float]]:
        return {c: (lo, hi) for c, lo, hi in self.ranges}

    def difference(self, other: TableSpec) -> str:
        """A short description of how `other` differs from self ('' when equal)."""
        mine, theirs = dict(self.columns), dict(other.columns)
        only_a = [c for c in mine if c not in theirs]
        only_b = [c for c in theirs if c not in mine]
        if only_a:
            return f"column {only_a[0]!r} missing"
        if only_b:
            return f"extra column {only_b[0]!r}"
        for c, kind in mine.items():
            if kind != theirs[c]:
                return f"column {c!r} is {theirs[c]} instead of {kind}"
        ra, rb = self.range_map, other.range_map
        for c in sorted(set(ra) | set(rb)):
            if ra.get(c) != rb.get(c):
                return f"declared range of {c!r} is {rb.get(c)} instead of {ra.get(c)}"
        return ""


def feature_tables(run_dir: str | Path, features_dir: str | Path | None = None) -> list[Path]:
    """The feature tables to select from, sorted by file name (the fold order of the reduce)."""
    d = Path(features_dir) if features_dir is not None else Path(run_dir) / FEATURES_DIR
    # Not only files: a directory or a dangling link under a table's name is a table that
    # cannot be used, named in a line (read_spec), not skipped without a word.
    paths = sorted(p for p in d.glob("*.parquet")
                   if not p.name.startswith(TMP_PREFIX)) if d.is_dir() else []
    if not paths:
        raise RunDirError(d, "no feature tables (*.parquet)",
                          "run `sas-pipe featurize RUN_DIR` first")
    return paths


def read_spec(path: Path, required: Sequence[str] | None = None) -> TableSpec:
    """The columns, dtypes and declared ranges of one table, without reading its rows.

    required: the key columns it must have (default: select's, the segment labels included;
    segment, which never reads the labels, asks for fewer)."""
    if path.is_dir():
        raise InputFileError(path, "a directory, not a feature table; move it away and run "
                             "`sas-pipe featurize` again")
    if path.is_symlink() and not path.exists():
        raise InputFileError(path, "a symbolic link to a file that does not exist")
    try:
        schema = pl.read_parquet_schema(path)
        meta = pl.read_parquet_metadata(path)
    except (OSError, ValueError, pl.exceptions.PolarsError) as exc:
        raise InputFileError(path, f"not a readable Parquet table ({exc})") from None
    if required is None:
        required = [c for c in KEY_COLUMNS if c != "t" and c not in OPTIONAL_KEY_COLUMNS]
    missing = [c for c in required if c not in schema]
    if missing:
        raise InputFileError(path, f"not a feature table: no column {missing[0]!r}")
    ranges: list[tuple[str, float, float]] = []
    raw = meta.get(RANGES_METADATA_KEY)
    if raw is not None:
        try:
            obj = json.loads(raw)
            for c, (lo, hi) in sorted(obj.items()):
                ranges.append((c, float(lo), float(hi)))
        except (ValueError, TypeError) as exc:
            raise InputFileError(path, f"metadata {RANGES_METADATA_KEY!r} is not a JSON object "
                                 f"of [lo, hi] pairs ({exc})") from None
    # A column featurize declared but the table lacks was dropped afterwards: the library's
    # globs would quietly match fewer columns and change the spaces (and the choices).
    dropped = [c for c, _, _ in ranges if c not in schema]
    if dropped:
        raise InputFileError(path, f"declares {len(dropped)} column(s) it does not have "
                             f"({', '.join(dropped[:3])}); the table was changed after "
                             "featurize: featurize it again")
    return TableSpec(tuple((c, str(t)) for c, t in schema.items()), tuple(ranges))


def check_numeric(path: Path, spec: TableSpec, columns: list[str]) -> None:
    """Feature columns used by the fit must be floating point (float64 by contract; float32 and
    integers are accepted and widened)."""
    kinds = dict(spec.columns)
    for c in columns:
        t = kinds[c]
        if not t.startswith(("Float", "Int", "UInt")):
            raise InputFileError(path, f"column {c!r} is {t}, expected float64")


def read_rows(path: Path, columns: list[str]) -> pl.DataFrame:
    """The table's rows (only `columns` plus the keys), ordered by step."""
    keys = ["demo_id", "step", "segment", "segment_index"]
    try:
        df = read_verified(path, list(dict.fromkeys(keys + columns)))
    except (OSError, ValueError, pl.exceptions.PolarsError) as exc:
        raise InputFileError(path, f"cannot read the table ({str(exc).splitlines()[0]}); "
                             "featurize it again") from None
    return df.sort("step")


def read_verified(path: Path, columns: list[str] | None = None) -> pl.DataFrame:
    """The table's `columns` (all by default), every data page checked against its CRC where
    the writer stored one (featurize does): polars' reader checks none, and a flipped byte in
    a float page was read silently. OSError (pyarrow's "CRC checksum verification failed")
    for a page that fails."""
    import pyarrow.parquet as pq

    table = pq.read_table(path, columns=columns, page_checksum_verification=True)
    return pl.from_arrow(table)  # type: ignore[return-value]


def check_finite(path: Path, df: pl.DataFrame, columns: list[str], nullable: set[str]) -> None:
    """NaN or infinity anywhere, or a null outside `nullable`, is an error naming the column and
    the demonstration. (A null sensor value means "no reading" and is allowed.)"""
    if not columns:
        return
    exprs = []
    for c in columns:
        col = pl.col(c).cast(pl.Float64)
        exprs.append((col.is_nan() | col.is_infinite()).any().alias(f"bad|{c}"))
        if c not in nullable:
            exprs.append(pl.col(c).is_null().any().alias(f"null|{c}"))
    flags = df.select(exprs).row(0, named=True)
    demo = df["demo_id"][0] if df.height else path.stem
    for key, bad in flags.items():
        if bad:
            kind, c = key.split("|", 1)
            what = "NaN or infinite values" if kind == "bad" else "null values"
            raise InputFileError(path, f"column {c!r} of demonstration {demo!r} has {what}; "
                                 "fix the feature table (or re-run featurize)")


def to_array(df: pl.DataFrame, columns: list[str]) -> np.ndarray:
    """(n, len(columns)) float64, null -> NaN."""
    if not columns:
        return np.zeros((df.height, 0))
    return df.select([pl.col(c).cast(pl.Float64) for c in columns]).to_numpy().astype(
        np.float64, copy=False)


def sensor_and_motor(spec: TableSpec) -> tuple[list[str], list[str], bool]:
    """(sensor columns, motor columns m. and a., whether there is a reward column)."""
    names = spec.names
    return ([c for c in names if c.startswith(SENSOR_PREFIX)],
            [c for c in names if c.startswith((MOTOR_PREFIX, ACTION_PREFIX))],
            REWARD_COLUMN in names)


def state_and_actions(path: Path, r: ResolvedAbstraction,
                      actions: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The state columns and action columns of abstraction `r` (DESIGN.md, featurize):
    "increment" (the paper's): state = sensors + m.<motor>.*, actions = a.<motor>.*;
    "absolute": state = sensors, actions = m.<motor>.*."""
    if actions == "absolute":
        return r.sensor_columns, r.level_columns
    if not r.action_columns:
        raise InputFileError(path, f"abstraction {r.name!r}: motor program {r.motor!r} has no "
                             f"{ACTION_PREFIX}{r.motor}.* columns (the change of each level per "
                             "step); re-run `sas-pipe featurize`, or select with --actions "
                             "absolute")
    return r.sensor_columns + r.level_columns, r.action_columns


def provenance(path: Path) -> dict:
    """What featurize recorded in a table's metadata (the log's digest, ...); {} for a table
    that records nothing readable."""
    try:
        prov = json.loads(pl.read_parquet_metadata(path).get(PROVENANCE_METADATA_KEY) or "{}")
    except Exception:  # noqa: BLE001  (damaged or foreign metadata: nothing recorded)
        return {}
    return prov if isinstance(prov, dict) else {}


def n_table_rows(path: Path) -> int:
    """Rows of a table, from its footer."""
    try:
        return int(pl.scan_parquet(path).select(pl.len()).collect().item())
    except (OSError, ValueError, pl.exceptions.PolarsError) as exc:
        raise InputFileError(path, f"not a readable Parquet table ({exc})") from None


def unlabelled_rows(path: Path) -> int:
    """Rows of a table without a recorded segment label (`segment` or `segment_index` null):
    all of them in a table featurized from a log without the segment topic."""
    try:
        return int(pl.scan_parquet(path).select(
            (pl.col("segment").is_null() | pl.col("segment_index").is_null()).sum()
        ).collect().item())
    except (OSError, ValueError, pl.exceptions.PolarsError) as exc:
        raise InputFileError(path, f"not a readable Parquet table ({exc})") from None


def no_labels_fix(run_dir: Path) -> str:
    """What to do with tables that have no recorded segments (said by select and load_demo)."""
    return (f"find the skills with `sas-pipe segment {run_dir}`, then run "
            f"`sas-pipe select {run_dir} --segments auto`")


def log_digests(run_dir: Path) -> dict[str, str]:
    """demo_id -> SHA-256 of each log in RUN/logs/ (cached by size and time)."""
    # imported here: the log readers (rosbags) cost every process that reads a feature table,
    # select's workers too, a tenth of a second or more, and only this needs them
    from sas_pipe.logs.sources import LogSource, logs_by_id

    out = {}
    for demo_id, log in logs_by_id(Path(run_dir) / LOGS_DIR).items():
        try:
            out[demo_id] = (cached_file_digest(log) if log.is_file()
                            else LogSource(log).digest)
        except OSError:
            continue
    return out


def stale_tables(run_dir: Path, tables: Sequence[Path]) -> dict[str, str]:
    """table name -> why it is out of date, for the tables made by featurize from a log of
    RUN/logs/ whose content is no longer what the table records (`log_digest` of its
    provenance): the log was replaced (another seed's recording) after featurize ran."""
    logs = log_digests(run_dir)
    out = {}
    for path in tables:
        demo_id = path.stem
        recorded = provenance(path).get("log_digest") if demo_id in logs else None
        if recorded is not None and recorded != logs[demo_id]:
            out[path.name] = (f"{path}: out of date: its log {LOGS_DIR}/{demo_id} changed since "
                              f"the table was made from it; run `sas-pipe featurize {run_dir}`")
    return out


def left_out_programs(paths: Sequence[Path]) -> dict[str, list[str]]:
    """{program: the tables whose log could not feed it} (featurize's provenance `left_out`:
    the program's columns are not in those tables; `Program.column_stem` names it)."""
    out: dict[str, list[str]] = {}
    for p in paths:
        for program in provenance(p).get("left_out") or {}:
            out.setdefault(program, []).append(p.name)
    return out


def without_columns(spec: TableSpec, columns: Iterable[str]) -> TableSpec:
    """`spec` less `columns` (a left-out program's, compared away between tables)."""
    gone = set(columns)
    return TableSpec(tuple(c for c in spec.columns if c[0] not in gone),
                     tuple(r for r in spec.ranges if r[0] not in gone))


@dataclass(frozen=True)
class LeftOut:
    """What featurize left out of some of a run's tables: every column of those programs (no
    table is compared on them) and {abstraction: why} for the abstractions that use them,
    which select and segment leave out of every table."""

    columns: tuple[str, ...] = ()
    abstractions: dict[str, str] = field(default_factory=dict)


def left_out(paths: Sequence[Path], library: Library) -> LeftOut:
    """The programs featurize left out of any of these tables (each table's provenance read
    once), their columns, and the library's abstractions that use them."""
    programs = left_out_programs(paths)
    if not programs:
        return LeftOut()
    from sas_pipe.programs.registry import all_programs  # the programs only when needed

    columns: list[str] = []
    why: dict[str, str] = {}
    for stem, tables in sorted(programs.items()):
        mine = [c for p in all_programs() if p.column_stem == stem for c in p.columns()]
        columns += mine
        for name in library.needing(mine):
            why.setdefault(name, f"program {stem} is missing from {len(tables)} table(s) "
                           f"(e.g. {tables[0]}), whose logs lack its inputs")
    return LeftOut(tuple(columns), why)


def left_out_line(abstractions: dict[str, str]) -> str | None:
    """select's and segment's one warning naming the abstractions left out of every table."""
    if not abstractions:
        return None
    whys = "; ".join(sorted(set(abstractions.values())))
    return (f"warning: {len(abstractions)} abstraction(s) left out of every table: "
            f"{', '.join(abstractions)} ({whys})")

"""The abstraction library: a TOML file of sensorimotor abstractions (DESIGN.md).

An abstraction couples sensor columns of the feature table (names or globs) with one motor
program: its `m.<program>.*` columns (the command levels in force) join the state and its
`a.<program>.*` columns (their change per step) are the actions, as in the paper (select's
`actions = "absolute"` instead takes m as the actions and leaves it out of the state). Both
featurize (which programs to run) and select (which columns make each candidate state space)
read the library through here.

Besides the abstractions, a library file holds the programs' robot-specific parameters (joint
names, ranges from the robot's limits, blob colours, the sonar's range): a `[sensors.<program>]`
or `[motors.<program>]` table each (sas_pipe.programs.params), so a library can describe
another robot's sensors and motors. A program whose table a library lacks takes the packaged
library's.
"""

from __future__ import annotations

import fnmatch
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sas_pipe.constants import ACTION_PREFIX, MOTOR_PREFIX, SENSOR_PREFIX
from sas_pipe.data_files import data_path
from sas_pipe.errors import InputFileError

DEFAULT_LIBRARY_FILE = "abstractions.toml"


@dataclass(frozen=True)
class Abstraction:
    """One candidate state space: sensor column patterns and a motor program."""

    name: str
    sensors: tuple[str, ...]
    motor: str

    @property
    def motor_pattern(self) -> str:
        return f"{MOTOR_PREFIX}{self.motor}.*"

    def sensor_columns(self, columns: Sequence[str]) -> list[str] | str:
        """Matched sensor columns in table order, or the first pattern that matched nothing."""
        sensor_cols = [c for c in columns if c.startswith(SENSOR_PREFIX)]
        chosen: list[str] = []
        for pattern in self.sensors:
            hits = [c for c in sensor_cols if fnmatch.fnmatchcase(c, pattern)]
            if not hits:
                return pattern
            chosen.extend(c for c in hits if c not in chosen)
        return chosen

    @property
    def action_pattern(self) -> str:
        return f"{ACTION_PREFIX}{self.motor}.*"

    def level_columns(self, columns: Sequence[str]) -> list[str]:
        """The motor program's m columns (command levels in force), in table order."""
        return [c for c in columns if fnmatch.fnmatchcase(c, self.motor_pattern)]

    def action_columns(self, columns: Sequence[str]) -> list[str]:
        """The motor program's a columns (change of each level per step), in table order."""
        return [c for c in columns if fnmatch.fnmatchcase(c, self.action_pattern)]


@dataclass(frozen=True)
class ResolvedAbstraction:
    """An abstraction bound to the columns of a concrete feature table.

    level_columns: m.<motor>.* (command levels in force); action_columns: a.<motor>.* (their
    change per step; empty in a table that has none, which only the absolute variant can use).
    """

    name: str
    motor: str
    sensor_columns: tuple[str, ...]
    level_columns: tuple[str, ...]
    action_columns: tuple[str, ...]


@dataclass(frozen=True)
class Library:
    path: Path
    abstractions: tuple[Abstraction, ...]
    # kind ("sensor", "motor") -> program name -> its parameter table, as the file gives them
    parameters: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        return [a.name for a in self.abstractions]

    def __getitem__(self, name: str) -> Abstraction:
        for a in self.abstractions:
            if a.name == name:
                return a
        raise KeyError(f"no abstraction {name!r} in {self.path}; known: {', '.join(self.names)}")

    def without(self, names: Iterable[str]) -> Library:
        drop = set(names)
        return Library(self.path, tuple(a for a in self.abstractions if a.name not in drop),
                       self.parameters)

    def needing(self, columns: Iterable[str]) -> list[str]:
        """The abstractions that use any of `columns` (the columns of programs a log could not
        feed), by name."""
        gone = list(columns)
        return [a.name for a in self.abstractions
                if any(fnmatch.fnmatchcase(c, pat) for c in gone
                       for pat in a.sensors + (a.motor_pattern, a.action_pattern))]

    def resolve(self, columns: Sequence[str]) -> list[ResolvedAbstraction]:
        """Bind every abstraction to `columns`; a pattern or motor program that matches nothing
        is an error naming the abstraction, the pattern and the library file."""
        out = []
        for a in self.abstractions:
            sensors = a.sensor_columns(columns)
            if isinstance(sensors, str):
                raise InputFileError(self.path, f"abstraction {a.name!r}: sensor column "
                                     f"{sensors!r} matches no column of the feature table")
            levels = a.level_columns(columns)
            if not levels:
                raise InputFileError(self.path, f"abstraction {a.name!r}: motor program "
                                     f"{a.motor!r} has no {a.motor_pattern} columns in the "
                                     "feature table")
            actions = a.action_columns(columns)
            if actions and [c.split(".", 2)[2] for c in actions] != [
                    c.split(".", 2)[2] for c in levels]:
                raise InputFileError(self.path, f"abstraction {a.name!r}: the {a.action_pattern} "
                                     f"columns do not match the {a.motor_pattern} columns one "
                                     "for one")
            out.append(ResolvedAbstraction(a.name, a.motor, tuple(sensors), tuple(levels),
                                           tuple(actions)))
        return out


def load_library(path: str | Path | None = None) -> Library:
    """Read a library file (default: the packaged data/abstractions.toml) and check its form."""
    path = Path(path) if path is not None else data_path(DEFAULT_LIBRARY_FILE)
    try:
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputFileError(path, "abstraction library not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"cannot read the abstraction library ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(path, f"not valid TOML ({exc})") from None
    entries = doc.get("abstraction")
    if not isinstance(entries, list) or not entries:
        raise InputFileError(path, "no [[abstraction]] tables")
    seen: set[str] = set()
    abstractions = []
    for i, entry in enumerate(entries):
        where = f"abstraction #{i + 1}"
        if not isinstance(entry, dict):
            raise InputFileError(path, f"{where} is not a table")
        name, sensors, motor = entry.get("name"), entry.get("sensors"), entry.get("motor")
        if not isinstance(name, str) or not name:
            raise InputFileError(path, f"{where}: 'name' must be a non-empty string")
        if name in seen:
            raise InputFileError(path, f"abstraction name {name!r} is used twice; names must be "
                                 "unique (suffix the motor program, e.g. 'HandleBlob@arm')")
        if (not isinstance(sensors, list) or not sensors
                or not all(isinstance(s, str) and s.startswith(SENSOR_PREFIX) for s in sensors)):
            raise InputFileError(path, f"abstraction {name!r}: 'sensors' must be a non-empty "
                                 f"list of column names or globs starting with {SENSOR_PREFIX!r}")
        if not isinstance(motor, str) or not motor or "." in motor:
            raise InputFileError(path, f"abstraction {name!r}: 'motor' must name a motor "
                                 "program, e.g. 'navigation'")
        unknown = set(entry) - {"name", "sensors", "motor"}
        if unknown:
            raise InputFileError(path, f"abstraction {name!r}: unknown key(s) "
                                 f"{', '.join(sorted(unknown))}")
        seen.add(name)
        abstractions.append(Abstraction(name, tuple(sensors), motor))
    unknown = set(doc) - {"abstraction", *PARAMETER_TABLES.values()}
    if unknown:
        raise InputFileError(path, f"unknown top-level key(s) {', '.join(sorted(unknown))} "
                             f"(a library has [[abstraction]], "
                             f"{', '.join(f'[{t}.<program>]' for t in PARAMETER_TABLES.values())})")
    return Library(path, tuple(abstractions), _parameters(path, doc))


# kind -> the file's table of that kind's program parameters (sas_pipe.programs.params)
PARAMETER_TABLES = {"sensor": "sensors", "motor": "motors"}


def _parameters(path: Path, doc: dict[str, Any]) -> dict[str, dict[str, dict[str, Any]]]:
    """The [sensors.<program>] and [motors.<program>] tables, checked for form (each program
    checks its own keys when built)."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for kind, table in PARAMETER_TABLES.items():
        programs = doc.get(table, {})
        if not isinstance(programs, dict) or not all(
                isinstance(v, dict) for v in programs.values()):
            raise InputFileError(path, f"[{table}] must hold one table per program, e.g. "
                                 f"[{table}.arm]")
        out[kind] = {name: dict(v) for name, v in programs.items()}
    return out

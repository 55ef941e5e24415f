"""The programs' robot-specific parameters: joint names, ranges from the robot's limits, blob
colours and bindings, the sonar's range. They come from the abstraction library file's
`[sensors.<program>]` and `[motors.<program>]` tables (data/abstractions.toml holds Spangle's),
never from constants, so a library file can describe another robot's sensors and motors.

A program built without parameters takes the packaged library's table of its name.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from typing import Any

from sas_pipe.errors import SasPipeError
from sas_pipe.programs.library import PARAMETER_TABLES, load_library

Parameters = Mapping[str, Mapping[str, Mapping[str, Any]]]   # kind -> program -> table


class ProgramParameterError(SasPipeError):
    """A program's parameter is missing from, or wrong in, the library file."""

    def __init__(self, kind: str, program: str, key: str, problem: str):
        self.kind, self.program, self.key = kind, program, key
        super().__init__(f"{kind} program {program!r}: parameter {key!r} {problem} (the "
                         f"abstraction library's [{PARAMETER_TABLES[kind]}.{program}] table)")


@lru_cache(maxsize=1)
def default_parameters() -> Parameters:
    """The packaged library's parameter tables (read once)."""
    return load_library().parameters


def parameters_of(kind: str, name: str, parameters: Parameters | None = None,
                  inherits: str | None = None) -> dict[str, Any]:
    """Program `name`'s table (of `parameters`, default the packaged library's), with the keys
    it lacks taken from program `inherits`' table of the same kind."""
    parameters = default_parameters() if parameters is None else parameters
    tables = parameters.get(kind, {})
    own = dict(tables.get(name, {}))
    if inherits is not None:
        return {**tables.get(inherits, {}), **own}
    return own


def number_pairs(kind: str, program: str, key: str, value: Any, n: int | None = None
                 ) -> list[tuple[float, float]]:
    """A parameter that is a list of [lo, hi] pairs (lo < hi), `n` of them if given."""
    ok = (isinstance(value, list) and (n is None or len(value) == n)
          and all(isinstance(p, list) and len(p) == 2
                  and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in p)
                  and p[0] < p[1] for p in value))
    if not ok:
        raise ProgramParameterError(kind, program, key, "must be a list of [lo, hi] pairs with "
                                    "lo < hi" + (f", {n} of them" if n is not None else ""))
    return [(float(lo), float(hi)) for lo, hi in value]


def names(kind: str, program: str, key: str, value: Any) -> tuple[str, ...]:
    """A parameter that is a list of distinct non-empty names."""
    if (not isinstance(value, list) or not value
            or not all(isinstance(v, str) and v for v in value) or len(set(value)) != len(value)):
        raise ProgramParameterError(kind, program, key, "must be a non-empty list of distinct "
                                    "names")
    return tuple(value)


def positive(kind: str, program: str, key: str, value: Any) -> float:
    """A parameter that is a number > 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ProgramParameterError(kind, program, key, "must be a number > 0")
    return float(value)

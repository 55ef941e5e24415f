"""Which programs a library needs: those with a column that one of its abstractions names."""

from __future__ import annotations

import fnmatch

from sas_pipe.errors import InputFileError
from sas_pipe.programs.library import PARAMETER_TABLES, Library
from sas_pipe.programs.params import ProgramParameterError, default_parameters
from sas_pipe.programs.program import Program
from sas_pipe.programs.registry import MOTORS, SENSORS, all_programs


def library_programs(library: Library) -> list[Program]:
    """Every registered program, each with the library's parameters (its table, or the
    packaged library's where the file has none); a table naming no registered program, or a
    parameter a program refuses, is an InputFileError naming the library file."""
    for kind, registry in (("sensor", SENSORS), ("motor", MOTORS)):
        for name in library.parameters.get(kind, {}):
            if name not in registry:
                raise InputFileError(library.path, f"[{PARAMETER_TABLES[kind]}.{name}] names no "
                                     f"registered {kind} program (known: "
                                     f"{', '.join(sorted(registry.names()))})")
    defaults = default_parameters()   # the packaged tables, where the library gives none
    merged = {kind: {name: {**defaults.get(kind, {}).get(name, {}),
                            **library.parameters.get(kind, {}).get(name, {})}
                     for name in registry.names()}
              for kind, registry in (("sensor", SENSORS), ("motor", MOTORS))}
    try:
        return all_programs(merged)
    except ProgramParameterError as exc:
        raise InputFileError(library.path, str(exc)) from None


def programs_for(library: Library | None) -> list[Program]:
    """Program instances whose columns the library uses (every program for `None`), with the
    library's parameters.

    Every sensor pattern and motor program of the library must match something that a
    registered program produces; otherwise the library's file and the pattern are named (an
    InputFileError raised by `Library.resolve`), before any log is read.
    """
    if library is None:
        return all_programs()
    programs = library_programs(library)
    columns = [c for p in programs for c in p.columns()]
    library.resolve(columns)  # raises, naming the pattern, if the library asks for a non-column
    patterns = [pat for a in library.abstractions for pat in a.sensors + (a.motor_pattern,)]
    return [p for p in programs
            if any(fnmatch.fnmatchcase(c, pat) for c in p.columns() for pat in patterns)]

"""Which programs a library needs: those with a column that one of its abstractions names."""

from __future__ import annotations

import fnmatch

from sas_pipe.programs.library import Library
from sas_pipe.programs.program import Program
from sas_pipe.programs.registry import all_programs


def programs_for(library: Library | None) -> list[Program]:
    """Program instances whose columns the library uses (every program for `None`).

    Every sensor pattern and motor program of the library must match something that a
    registered program produces; otherwise the library's file and the pattern are named (an
    InputFileError raised by `Library.resolve`), before any log is read.
    """
    programs = all_programs()
    if library is None:
        return programs
    columns = [c for p in programs for c in p.columns()]
    library.resolve(columns)  # raises, naming the pattern, if the library asks for a non-column
    patterns = [pat for a in library.abstractions for pat in a.sensors + (a.motor_pattern,)]
    return [p for p in programs
            if any(fnmatch.fnmatchcase(c, pat) for c in p.columns() for pat in patterns)]

"""How the `sas-pipe` program ends: by the interpreter's normal exit, or, where the command
allowed it (`skip_teardown`), by the exit handlers alone, without the interpreter's teardown.

Why: after `sas-pipe select` has written and closed its outputs and shut its workers down,
the interpreter's teardown of the modules it imported (polars, pyarrow, numpy, SciPy) and of
their objects took another 0.2-0.3 s before the process ended. Skipping it loses nothing the
command has not already finished: every exit handler (`atexit`: multiprocessing's, the
executors', the libraries' own) still runs, in its order, and stdout and stderr are flushed.
Only a command whose every output is written and closed before it returns may allow it (a
file object left open would lose its buffer: the teardown is what closes it).
"""

from __future__ import annotations

import atexit
import os
import sys

_skip = [False]


def skip_teardown() -> None:
    """Called by a command that has written and closed all it writes: the program (not a
    test's in-process call, which never reaches `exit_program`) then ends without the
    interpreter's teardown."""
    _skip[0] = True


def exit_program(code: int) -> None:
    """End the program with `code`: normally (SystemExit), or, after `skip_teardown`, by
    running the exit handlers and flushing the standard streams, then `os._exit`."""
    if not _skip[0]:
        raise SystemExit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):   # a closed pipe: nothing more can be written to it
            pass
    os._exit(code)

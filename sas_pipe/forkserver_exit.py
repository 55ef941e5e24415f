"""Imported first by an Engine's fork server (its `preload`): the server ends without the
interpreter's teardown.

Why: the fork server has imported numpy, polars, SciPy and pyarrow for its workers, and when
the stage exits it ends by SystemExit, whose teardown of those modules takes 0.1-0.2 s. It
holds the stage's stdout and stderr all that time (it inherits them), so a caller that reads
the stage's output to its end (`subprocess.run(capture_output=True)`, `$(sas-pipe ...)`, a
pipe) waited for it after the stage itself had exited. The server holds no data and writes no
file: nothing is lost by skipping the teardown.

The handler is registered only when this module is imported by the fork server's main
(`multiprocessing.forkserver.main`, found on the importing stack); anywhere else importing it
does nothing, so a test or a tool that imports every module keeps its own exit code.
"""

from __future__ import annotations

import atexit
import os
import sys


def _imported_by_fork_server() -> bool:
    frame = sys._getframe(1)
    while frame is not None:
        code = frame.f_code
        if code.co_name == "main" and code.co_filename.endswith(
                os.path.join("multiprocessing", "forkserver.py")):
            return True
        frame = frame.f_back
    return False


def _exit_now(pid: int) -> None:
    # the server itself only: its forked workers inherit the handler, and exit their own way
    if os.getpid() == pid:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError, AttributeError):
                pass
        os._exit(0)


# the fork server's pid where the exit is armed (its workers inherit the value), else None
ARMED_FOR: int | None = None

if _imported_by_fork_server():
    # registered before the preloaded modules' own handlers, so it runs after them (LIFO)
    ARMED_FOR = os.getpid()
    atexit.register(_exit_now, ARMED_FOR)

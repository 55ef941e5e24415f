"""SciPy's BLAS and LAPACK routines the solves call (`routines()`), imported on first use.

Why on first use: select's driver solves nothing when it has workers, and importing
scipy.linalg took about a fifth of a second of its start-up, on the path before its first
batch. Its workers' fork server imports scipy.linalg before any task (select's
WORKER_PRELOAD).

Why the limit: BLAS runs single-threaded in every solve (sas_pipe.engine's tasks, select's
driver), so that the numbers do not depend on the machine's core count. threadpoolctl limits
only the libraries loaded when a limit is entered, and SciPy carries its own OpenBLAS: loaded
here for the first time, inside a task's limit, it would run on every core. So when this
import is the one that loads scipy.linalg, SciPy's BLAS is limited to one thread for the rest
of the process.
"""

from __future__ import annotations

import sys
from types import SimpleNamespace

_ROUTINES: SimpleNamespace | None = None
_KEPT: list[object] = []    # the limit set at first use (kept: leaving it would lift it)


def routines() -> SimpleNamespace:
    """daxpy, dsyrk (scipy.linalg.blas), dpotrs and dtrtrs (scipy.linalg.lapack)."""
    global _ROUTINES
    if _ROUTINES is None:
        fresh = "scipy.linalg" not in sys.modules
        from scipy.linalg.blas import daxpy, dsyrk
        from scipy.linalg.lapack import dpotrs, dtrtrs
        if fresh:
            from threadpoolctl import threadpool_limits
            _KEPT.append(threadpool_limits(limits=1, user_api="blas"))
        _ROUTINES = SimpleNamespace(daxpy=daxpy, dsyrk=dsyrk, dpotrs=dpotrs, dtrtrs=dtrtrs)
    return _ROUTINES

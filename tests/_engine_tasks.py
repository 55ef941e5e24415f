"""Top-level task functions for the engine tests (spawned workers must be able to import them)."""

from sas_pipe.errors import SasPipeError


def square(x: int) -> int:
    return x * x


def fails_on_three(x: int) -> int:
    if x == 3:
        raise SasPipeError(f"item {x} is bad")
    return x


def crashes(x: int) -> int:
    raise ZeroDivisionError("a bug, not a user error")


def pid(_: object) -> int:
    """The worker's process id (to see which process ran an item)."""
    import os

    return os.getpid()


def slow_pid(_: object) -> int:
    """The process id, after longer than the engine's QUICK_S (so the batch starts its pool)."""
    import os
    import time

    from sas_pipe.engine import QUICK_S

    time.sleep(QUICK_S + 0.3)
    return os.getpid()


def slow_square(x: int) -> int:
    import time

    from sas_pipe.engine import QUICK_S

    time.sleep(QUICK_S + 0.1)
    return x * x


def segfaults_on_three(x: int) -> int:
    """Item 3 kills its worker process with SIGSEGV (as PyBullet on a damaged state did)."""
    import os
    import signal

    if x == 3:
        os.kill(os.getpid(), signal.SIGSEGV)
    return x


def loaded(module: str) -> tuple[bool, int]:
    """(whether `module` was imported in this worker before the item, its parent's pid)."""
    import os
    import sys

    return module in sys.modules, os.getppid()


def fork_server_exit_armed(_: object) -> tuple[int | None, int]:
    """(the pid sas_pipe.forkserver_exit armed its exit for, this worker's parent's pid)."""
    import os

    from sas_pipe import forkserver_exit

    return forkserver_exit.ARMED_FOR, os.getppid()


class Unpickled:
    """An item that counts, per process, how often it was unpickled (`__setstate__`)."""

    count = 0

    def __init__(self, x: int):
        self.x = x

    def __setstate__(self, state: dict) -> None:
        type(self).count += 1
        self.__dict__.update(state)


def x_of(item: Unpickled) -> int:
    return item.x

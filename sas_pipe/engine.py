"""Run a stage's independent work items on a local process pool or as Ray tasks.

Every stage's batch is a list of items (a seed, a log, a feature table) and a top-level function
that turns one item into a small picklable result. The engine only schedules: results come back
keyed by item, so the caller combines them in its own deterministic order whatever the engine.
A failing item does not stop the others: its SasPipeError message is returned in its place.
"""

from __future__ import annotations

import concurrent.futures as cf
import importlib.util
import itertools
import multiprocessing
import os
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Generator, Iterable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Self

import click
from threadpoolctl import ThreadpoolController

from sas_pipe.errors import ConfigError, SasPipeError

ENGINES = ("local", "ray")

# An item that takes less than this runs in the stage's own process (Engine._here_while_quick):
# a spawned worker costs 1-2 s of imports before its first item (PyBullet, Polars, SciPy),
# and a rerun's items (an existing log, an up-to-date table) take milliseconds each.
QUICK_S = 0.5
# Imported first by a fork server (Engine's `preload`): it exits without the interpreter's
# teardown, which held the stage's stdout and stderr open after the stage had exited.
FORKSERVER_EXIT = "sas_pipe.forkserver_exit"
RAY_MISSING = "--engine ray needs Ray, which is not installed: pip install 'sas-pipe[ray]'"


def usable_cores() -> int:
    """The cores this process may run on: its CPU affinity (a container's or `taskset`'s limit),
    not the machine's count; os.cpu_count() where the platform has no affinity."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def available_memory_mb() -> float | None:
    """The memory new processes can have without swapping (MiB): MemAvailable of /proc/meminfo
    (free memory plus the caches the kernel can drop), else the free pages os.sysconf reports;
    None where neither is known."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) / 1024   # kB
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 2 ** 20
    except (AttributeError, ValueError, OSError):
        return None


def default_workers(worker_memory_mb: float = 0.0) -> int:
    """The workers a batch gets unless told: one per usable core, fewer when each needs
    `worker_memory_mb` and the machine's available memory holds fewer of them; at least one."""
    workers = usable_cores()
    if worker_memory_mb > 0:
        memory = available_memory_mb()
        if memory is not None:
            workers = min(workers, int(memory // worker_memory_mb))
    return max(1, workers)


@dataclass(frozen=True)
class EngineConfig:
    """Where a batch runs.

    workers: processes (local) or concurrent tasks (ray); 1 runs in this process. None (the
      default): `default_workers`, one per core this process may use, capped by the available
      memory for a stage whose workers need much (select's, sas_pipe.select.stage).
    engine: "local" (a process pool, the default) or "ray".
    ray_address: passed to ray.init (None starts or joins a local Ray instance).
    progress: draw a progress bar on stderr.
    """

    workers: int | None = None
    engine: str = "local"
    ray_address: str | None = None
    progress: bool = True

    def __post_init__(self) -> None:
        if self.workers is not None and (isinstance(self.workers, bool)
                                         or not isinstance(self.workers, int)
                                         or self.workers < 1):
            raise ConfigError("workers", self.workers, "a whole number >= 1, or None (one per "
                              "usable core)")
        if self.engine not in ENGINES:
            raise ConfigError("engine", self.engine, f"one of {', '.join(ENGINES)}")
        # Say so before a stage creates anything, not when its first batch starts.
        if self.engine == "ray" and importlib.util.find_spec("ray") is None:
            raise SasPipeError(RAY_MISSING)


@dataclass
class Outcome:
    item: Any
    result: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


# (len(sys.modules) when made, the controller): see single_thread_blas
_CONTROLLER: tuple[int, ThreadpoolController] | None = None


def single_thread_blas() -> Any:
    """A context in which BLAS runs on one thread: threadpoolctl's
    threadpool_limits(limits=1, user_api="blas"), from a controller kept between calls.

    Why: threadpool_limits finds the loaded BLAS libraries afresh every time (it reads
    /proc/self/maps and opens every library it names), about 8 ms of mostly system time, and
    _call is entered once per item: select's 360 solve tasks spent 2.8 s in it. The
    libraries only change when something is imported, so the controller is made again
    whenever sys.modules has grown or shrunk since."""
    global _CONTROLLER
    n = len(sys.modules)
    if _CONTROLLER is None or _CONTROLLER[0] != n:
        _CONTROLLER = (n, ThreadpoolController())
    return _CONTROLLER[1].limit(limits=1, user_api="blas")


def _call(fn: Callable[[Any], Any], item: Any) -> Outcome:
    """Run one item in a worker (or in this process when workers == 1).

    BLAS runs single-threaded inside every task, whatever the engine: a multi-threaded BLAS
    splits its sums differently with the thread count (Ray's workers get 1 thread, a local
    pool's get all cores), which moves results in the last bits, and the ill-conditioned
    solves of select amplify that past 1e-12. Parallelism comes from the workers instead.
    The project's own errors become data (the batch goes on), and so does an OSError (a
    directory where a file was expected, a full disk, EACCES: that item fails, in one line
    naming the path, and the others go on); bugs propagate.
    """
    with single_thread_blas():
        try:
            return Outcome(item, fn(item))
        except SasPipeError as exc:
            return Outcome(item, None, str(exc))
        except OSError as exc:
            reason = exc.strerror or str(exc) or type(exc).__name__
            return Outcome(item, None, f"{exc.filename}: {reason}" if exc.filename else reason)


def _call_away(fn: Callable[[Any], Any], item: Any) -> Outcome:
    """`_call` in a worker: the outcome comes back without its item, which the caller holds
    and puts back (`_local_iter`, `_in_flight`). Why: a task's input used to travel back
    through the pipe with its result; select's solve tasks carry a megabyte of fold
    statistics each, pickled, sent and unpickled again for nothing (a second of CPU of a
    20-demonstration select)."""
    outcome = _call(fn, item)
    outcome.item = None
    return outcome


def _submitted_later(pool: cf.ProcessPoolExecutor, fn: Callable[[Any], Any], item: Any
                     ) -> cf.Future:
    """A future of `pool.submit(_call, fn, item)`, submitted from a thread."""
    outer: cf.Future = cf.Future()

    def copy(inner: cf.Future) -> None:
        if inner.cancelled():
            outer.cancel()
        elif inner.exception() is not None:
            outer.set_exception(inner.exception())
        else:
            outer.set_result(inner.result())

    def run() -> None:
        try:
            pool.submit(_call, fn, item).add_done_callback(copy)
        except BaseException as exc:   # noqa: BLE001 (a broken or shut pool: .result() raises it)
            outer.set_exception(exc)

    threading.Thread(target=run, name="engine-submit", daemon=True).start()
    return outer


def _import(module: str) -> None:
    """A worker's first task from Engine.warm: import the stage's task module."""
    importlib.import_module(module)


WORKER_DIED = ("the worker process running it died (a crash in native code, or killed); "
               "the other items went on")


def progress_bar(n: int, label: str, enabled: bool, steps: bool = False):
    """The project's progress bar on stderr, over `n` steps (`with ... as bar: bar.update(1)`);
    a bar that draws nothing when not `enabled` (-q, not a terminal) or there is nothing to do.
    The engine's batches draw it; a stage that runs no batch (report) draws its own, and with
    `steps` names the step under way: `bar.update(0, "figures")`."""
    if not (enabled and n):
        return _NullBar()
    if not steps:
        return click.progressbar(length=n, label=label, file=sys.stderr, show_pos=True,
                                 show_eta=True)
    # update_min_steps=0: a step's name shows when it starts (`update(0, name)`)
    return click.progressbar(length=n, label=label, file=sys.stderr, show_pos=True,
                             show_eta=True, item_show_func=lambda s: s, update_min_steps=0)



class _NullBar:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n: int, current_item: object = None) -> None:
        pass


def _exit_with_parent(parent: int, period_s: float = 1.0, forked: bool = False) -> None:
    """A worker's initializer: a daemon thread that ends the worker once its parent is gone.

    Why: a stage killed by a signal (SIGTERM, SIGKILL) runs no cleanup, and a spawned pool
    worker waits on its task queue for ever: two refine runs stopped with `kill` left their
    workers alive an hour later. The worker is re-parented when its parent dies, so its
    parent id changes. `forked`: the worker was forked by a fork server (`Engine`'s
    `preload`), its parent, which stays while any of its workers does: the stage's process
    id is probed instead (gone once the stage has exited and been reaped)."""
    def watch() -> None:
        while _alive(parent) if forked else os.getppid() == parent:
            time.sleep(period_s)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:     # another user's process now has the id: not the stage
        return False
    return True


class Engine:
    """An open engine: the process pool (or Ray connection) a stage's phases share.

    A stage with several phases (select: the statistics map, then the per-step trends) opens
    one Engine and passes it to each `run_tasks` / `iter_tasks` call, so the spawned workers
    import numpy, polars and scipy once (about 2 s each) instead of once per phase.
    """

    def __init__(self, cfg: EngineConfig, worker_memory_mb: float = 0.0,
                 preload: Sequence[str] = ()):
        """`worker_memory_mb`: what one worker of this stage needs, which caps the default
        number of workers (`default_workers`); a number given in `cfg.workers` stands.

        `preload`: modules a fork server imports once, from which the local pool's workers
        are forked (multiprocessing's forkserver), instead of spawning each to import them
        (a second or more of CPU each, on cores the stage shares); a forked worker also
        exits without the interpreter's teardown. Only for modules whose import starts no
        thread a fork would lose (select's numerics: numpy, SciPy, Polars and pyarrow start
        their pools when first used, not when imported; PyBullet is not among them). Empty
        (the default): spawned workers."""
        self.cfg = cfg
        self.preload = tuple(preload)
        self.workers = (cfg.workers if cfg.workers is not None
                        else default_workers(worker_memory_mb))
        self._pool: cf.ProcessPoolExecutor | None = None
        self._closing: threading.Thread | None = None
        self._warmed: set[str] = set()
        self._forked = False
        self._starting: threading.Thread | None = None   # warm()'s, with a fork server

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self._started()
        if self._closing is not None:
            self._closing.join()
            self._closing = None
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None

    def release(self) -> None:
        """The stage has no more batches: the local pool's workers are told to exit now, and
        leaving the Engine waits for them (their exit, a few tenths of a second of
        interpreter teardown each, then overlaps what the stage does meanwhile: select
        writes its outputs). No batch may run on it after this."""
        self._started()
        if self._pool is not None and self._closing is None:
            pool, self._pool = self._pool, None
            self._closing = threading.Thread(target=pool.shutdown,
                                             kwargs={"cancel_futures": True},
                                             name="engine-release", daemon=True)
            self._closing.start()

    def warm(self, module: str) -> None:
        """Start the local pool's workers now, each importing `module` (the stage's task
        module), so that their start-up (a second or two of imports each) runs while the
        stage prepares its first batch instead of after it. Nothing with one worker (the
        items run here) or Ray.

        With a fork server (`preload`), forking a worker waits for the server to have
        imported its modules: the workers are started from a thread, so that this process
        goes on meanwhile (the stage's first batch waits for them, as for any worker)."""
        if self.cfg.engine != "local" or self.workers == 1 or module in self._warmed:
            return
        self._warmed.add(module)
        pool = self._local_pool()

        def start() -> None:
            try:
                for _ in range(self.workers):   # a process per task while none is idle
                    pool.submit(_import, module)
            except (BrokenProcessPool, RuntimeError):   # broken or shut down meanwhile
                pass

        if not self._forked:
            start()
            return
        self._started()
        self._starting = threading.Thread(target=start, name="engine-warm", daemon=True)
        self._starting.start()

    def submit(self, fn: Callable[[Any], Any], item: Any) -> cf.Future:
        """Run one item beside the batches, now: on the local pool (started if need be) when
        there is one, else (one worker, Ray) in a thread of this process. The future's result
        is the item's Outcome. For work a stage would otherwise do in a thread of its own,
        where it holds the interpreter's lock against the stage's main thread (select's code
        digest, a third of a second of parsing, while its driver screens the tables)."""
        if self.cfg.engine == "local" and self.workers > 1:
            if self._starting is None:
                return self._local_pool().submit(_call, fn, item)
            # warm()'s thread is forking the workers, which holds the pool's lock until the
            # fork server has imported its modules (a few tenths of a second): submitted from
            # a thread, so that the caller goes on meanwhile
            return _submitted_later(self._local_pool(), fn, item)
        fut: cf.Future = cf.Future()

        def run() -> None:   # not _call: its BLAS limit is the process', not this thread's
            try:
                fut.set_result(Outcome(item, fn(item)))
            except SasPipeError as exc:
                fut.set_result(Outcome(item, None, str(exc)))
            except BaseException as exc:   # noqa: BLE001 (the caller's .result() raises it)
                fut.set_exception(exc)

        threading.Thread(target=run, name="engine-submit", daemon=True).start()
        return fut

    def _started(self) -> None:
        """Wait for warm()'s thread, if any, to have started the workers."""
        if self._starting is not None:
            self._starting.join()
            self._starting = None

    def _local_pool(self) -> cf.ProcessPoolExecutor:
        if self._closing is not None:
            raise RuntimeError("Engine.release() was called: no batch may run on it after")
        if self._pool is None:
            # spawn, not fork: PyBullet, Polars and BLAS threads do not survive a fork safely;
            # a fork server that has only imported `preload` runs none of them yet
            forked = self._forked = (bool(self.preload) and "forkserver"
                                     in multiprocessing.get_all_start_methods())
            if forked:
                ctx = multiprocessing.get_context("forkserver")
                ctx.set_forkserver_preload([FORKSERVER_EXIT, *self.preload])
            else:
                ctx = multiprocessing.get_context("spawn")
            self._pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                                initializer=_exit_with_parent,
                                                initargs=(os.getpid(), 1.0, forked))
        return self._pool

    def iter(self, fn: Callable[[Any], Any], items: Sequence[Any],
             label: str = "", quick_here: bool = False) -> Iterator[tuple[int, Outcome]]:
        """Yield (index into items, outcome) as each item finishes.

        For reductions (select's sum of statistics): the caller folds each result in and
        drops it, so memory holds at most about `workers` results at once, never the whole
        batch. At most 2 x workers items are in flight, for the same reason.

        With `quick_here`, before its pool is started, an Engine runs items in this process
        while they are quick (`_here_while_quick`): a batch of done items (a rerun's existing
        logs and up-to-date tables) spawns no workers, whose imports alone take seconds each.
        Only for items whose inputs cannot crash native code: an item run here that dies takes
        the stage with it, where a worker's death fails only its item (`_local_iter`). record
        (a fresh simulation per seed) and featurize (CRC-checked logs) ask for it; evaluate
        and refine, which restore saved simulator states, do not.
        """
        items = list(items)
        if not items:
            return
        with progress_bar(len(items), label, self.cfg.progress) as bar:
            if self.cfg.engine == "ray":
                yield from _in_flight(_ray_backend(fn, self.cfg, self.workers), items,
                                      2 * self.workers, bar)
                return
            if self.workers == 1:
                for i, item in enumerate(items):
                    yield i, _call(fn, item)
                    bar.update(1)
                return
            start, running = 0, {}
            if quick_here and self._pool is None:
                start, running = yield from self._here_while_quick(fn, items, bar)
            if start < len(items) or running:
                yield from self._local_iter(fn, items, bar, start, running)

    def _here_while_quick(self, fn: Callable[[Any], Any], items: list[Any], bar: Any
                          ) -> Generator[tuple[int, Outcome], None, tuple[int, dict[Any, int]]]:
        """Run items here, in order, while each takes under QUICK_S; yield their outcomes.

        Once an item has run QUICK_S, the batch has work: the pool starts while the item goes
        on here, and the next `workers - 1` items are submitted to it, so that `workers` items
        run at once, as in a pool (the results are the same wherever an item runs: BLAS is
        single-threaded in both, `_call`). Returns (the index of the first item not yet
        submitted, {future: index} of those running in the pool)."""
        for i, item in enumerate(items):
            early: dict[Any, int] = {}

            def start_pool(first: int = i + 1, early: dict[Any, int] = early) -> None:
                pool = self._local_pool()
                for j in range(first, min(first + self.workers - 1, len(items))):
                    early[pool.submit(_call_away, fn, items[j])] = j

            timer = threading.Timer(QUICK_S, start_pool)
            timer.daemon = True
            timer.start()
            try:
                outcome = _call(fn, item)
            finally:
                timer.cancel()
                timer.join()     # a pool being started is started before going on
            bar.update(1)
            yield i, outcome
            if self._pool is not None:
                return i + 1 + len(early), early
        return len(items), {}

    def _local_iter(self, fn: Callable[[Any], Any], items: Sequence[Any], bar: Any,
                    start: int = 0, early: dict[Any, int] | None = None
                    ) -> Iterator[tuple[int, Outcome]]:
        """The process pool's submit/wait loop. A worker that dies (signal 11 in PyBullet,
        kill -9) breaks the whole pool: every item in flight then fails with
        BrokenProcessPool, not only the one that crashed. Those items are run again one at
        a time on a new pool, so the one that crashes again fails alone, as its own item."""
        todo = deque((i, items[i]) for i in range(start, len(items)))
        alone: deque[tuple[int, Any]] = deque()
        # items the quick phase (`_here_while_quick`) already submitted to the pool
        running: dict[cf.Future, tuple[int, Any, bool]] = {
            fut: (i, items[i], False) for fut, i in (early or {}).items()}
        limit = 2 * self.workers
        try:
            while todo or alone or running:
                if alone:
                    if not running:
                        i, item = alone.popleft()
                        running[self._local_pool().submit(_call_away, fn, item)] = (i, item, True)
                else:
                    while todo and len(running) < limit:
                        i, item = todo.popleft()
                        running[self._local_pool().submit(_call_away, fn, item)] = (i, item, False)
                broke = False
                for fut in cf.wait(list(running), return_when=cf.FIRST_COMPLETED)[0]:
                    i, item, solo = running.pop(fut)
                    try:
                        outcome = fut.result()
                        outcome.item = item
                    except BrokenProcessPool:
                        broke = True
                        if not solo:
                            alone.append((i, item))
                            continue
                        outcome = Outcome(item, None, WORKER_DIED)
                    bar.update(1)
                    yield i, outcome
                if broke:
                    for fut, (i, item, _) in running.items():   # not done yet: again, alone
                        fut.cancel()
                        alone.append((i, item))
                    running.clear()
                    self._drop_pool()
        except BaseException:
            for fut in running:
                fut.cancel()
            raise

    def _drop_pool(self) -> None:
        self._started()
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None


class _Backend:
    """How one engine submits an item, waits for any of its handles, and reads a result."""

    def __init__(self, submit: Callable[[Any], Any], wait: Callable[[list[Any]], Iterable[Any]],
                 result: Callable[[Any], Outcome], cancel: Callable[[Any], None]):
        self.submit, self.wait, self.result, self.cancel = submit, wait, result, cancel


def _ray_backend(fn: Callable[[Any], Any], cfg: EngineConfig, workers: int) -> _Backend:
    try:
        import ray
    except ImportError:
        raise SasPipeError(RAY_MISSING) from None
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"log_to_driver": False, "include_dashboard": False}
        if cfg.ray_address:
            kwargs["address"] = cfg.ray_address
        else:
            kwargs["num_cpus"] = workers
        ray.init(**kwargs)
    remote = ray.remote(_call_away)
    return _Backend(submit=lambda item: remote.remote(fn, item),
                    wait=lambda handles: ray.wait(handles, num_returns=1)[0],
                    result=ray.get,
                    cancel=lambda ref: ray.cancel(ref))


def _in_flight(backend: _Backend, items: Sequence[Any], limit: int, bar: Any, start: int = 0,
               running: dict[Any, int] | None = None) -> Iterator[tuple[int, Outcome]]:
    """The one submit/wait loop: keep `limit` items running, yield each as it finishes.
    `start`, `running`: the items before `start` are done or in `running` (handle: index)."""
    todo = itertools.islice(enumerate(items), start, None)
    running = dict(running or {})

    def submit_next() -> None:
        nxt = next(todo, None)
        if nxt is not None:
            running[backend.submit(nxt[1])] = nxt[0]

    for _ in range(limit - len(running)):
        submit_next()
    try:
        while running:
            for handle in backend.wait(list(running)):
                i = running.pop(handle)
                submit_next()
                bar.update(1)
                outcome = backend.result(handle)
                outcome.item = items[i]    # the task sent it back without (`_call_away`)
                yield i, outcome
    except BaseException:
        for handle in running:
            backend.cancel(handle)
        raise


def run_tasks(fn: Callable[[Any], Any], items: Iterable[Any], cfg: EngineConfig | Engine,
              label: str = "", quick_here: bool = False) -> list[Outcome]:
    """Apply `fn` to every item; return the outcomes in the order of `items`."""
    items = list(items)
    outcomes: list[Outcome | None] = [None] * len(items)
    for i, outcome in iter_tasks(fn, items, cfg, label, quick_here):
        outcomes[i] = outcome
    return outcomes  # type: ignore[return-value]


def iter_tasks(fn: Callable[[Any], Any], items: Sequence[Any], cfg: EngineConfig | Engine,
               label: str = "", quick_here: bool = False) -> Iterator[tuple[int, Outcome]]:
    """`Engine.iter` on `cfg`'s open Engine, or on a fresh one closed when the batch ends."""
    if isinstance(cfg, Engine):
        yield from cfg.iter(fn, items, label, quick_here)
        return
    with Engine(cfg) as engine:
        yield from engine.iter(fn, items, label, quick_here)

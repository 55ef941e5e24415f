"""Run a stage's independent work items on a local process pool or as Ray tasks.

Every stage's batch is a list of items (a seed, a log, a feature table) and a top-level function
that turns one item into a small picklable result. The engine only schedules: results come back
keyed by item, so the caller combines them in its own deterministic order whatever the engine.
A failing item does not stop the others: its SasPipeError message is returned in its place.
"""

from __future__ import annotations

import concurrent.futures as cf
import importlib.util
import multiprocessing
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import click
from threadpoolctl import threadpool_limits

from sas_pipe.errors import ConfigError, SasPipeError

ENGINES = ("local", "ray")
RAY_MISSING = "--engine ray needs Ray, which is not installed: pip install 'sas-pipe[ray]'"


@dataclass(frozen=True)
class EngineConfig:
    """Where a batch runs.

    workers: processes (local) or concurrent tasks (ray); 1 runs in this process.
    engine: "local" (a process pool, the default) or "ray".
    ray_address: passed to ray.init (None starts or joins a local Ray instance).
    progress: draw a progress bar on stderr.
    """

    workers: int = 1
    engine: str = "local"
    ray_address: str | None = None
    progress: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.workers, int) or self.workers < 1:
            raise ConfigError("workers", self.workers, "a whole number >= 1")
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


def _call(fn: Callable[[Any], Any], item: Any) -> Outcome:
    """Run one item in a worker (or in this process when workers == 1).

    BLAS runs single-threaded inside every task, whatever the engine: a multi-threaded BLAS
    splits its sums differently with the thread count (Ray's workers get 1 thread, a local
    pool's get all cores), which moves results in the last bits, and the ill-conditioned
    solves of select amplify that past 1e-12. Parallelism comes from the workers instead.
    The project's own errors become data (the batch goes on); bugs propagate.
    """
    with threadpool_limits(limits=1, user_api="blas"):
        try:
            return Outcome(item, fn(item))
        except SasPipeError as exc:
            return Outcome(item, None, str(exc))


def _bar(n: int, label: str, enabled: bool):
    return click.progressbar(length=n, label=label, file=sys.stderr,
                             show_pos=True, show_eta=True) if enabled and n else _NullBar()


class _NullBar:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n: int) -> None:
        pass


def run_tasks(fn: Callable[[Any], Any], items: Iterable[Any], cfg: EngineConfig,
              label: str = "") -> list[Outcome]:
    """Apply `fn` to every item; return the outcomes in the order of `items`."""
    items = list(items)
    outcomes: list[Outcome | None] = [None] * len(items)
    for i, outcome in iter_tasks(fn, items, cfg, label):
        outcomes[i] = outcome
    return outcomes  # type: ignore[return-value]


def iter_tasks(fn: Callable[[Any], Any], items: Sequence[Any], cfg: EngineConfig,
               label: str = "") -> Iterator[tuple[int, Outcome]]:
    """Yield (index into items, outcome) as each item finishes.

    For reductions (select's sum of statistics): the caller folds each result in and drops it,
    so memory holds at most about `workers` results at once, never the whole batch. At most
    2 x workers items are in flight, for the same reason.
    """
    items = list(items)
    if not items:
        return
    with _bar(len(items), label, cfg.progress) as bar:
        if cfg.engine == "ray":
            yield from _iter_ray(fn, items, cfg, bar)
        elif cfg.workers == 1:
            for i, item in enumerate(items):
                yield i, _call(fn, item)
                bar.update(1)
        else:
            # spawn, not fork: PyBullet, Polars and BLAS threads do not survive a fork safely.
            ctx = multiprocessing.get_context("spawn")
            with cf.ProcessPoolExecutor(max_workers=cfg.workers, mp_context=ctx) as pool:
                todo = iter(enumerate(items))
                running: dict[cf.Future, int] = {}

                def submit_next() -> None:
                    nxt = next(todo, None)
                    if nxt is not None:
                        running[pool.submit(_call, fn, nxt[1])] = nxt[0]

                for _ in range(2 * cfg.workers):
                    submit_next()
                try:
                    while running:
                        done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                        for fut in done:
                            i = running.pop(fut)
                            submit_next()
                            bar.update(1)
                            yield i, fut.result()
                except BaseException:
                    for fut in running:
                        fut.cancel()
                    raise


def _iter_ray(fn: Callable[[Any], Any], items: Sequence[Any], cfg: EngineConfig,
              bar: Any) -> Iterator[tuple[int, Outcome]]:
    try:
        import ray
    except ImportError:
        raise SasPipeError(RAY_MISSING) from None
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"log_to_driver": False, "include_dashboard": False}
        if cfg.ray_address:
            kwargs["address"] = cfg.ray_address
        else:
            kwargs["num_cpus"] = cfg.workers
        ray.init(**kwargs)
    remote = ray.remote(_call)
    todo = iter(enumerate(items))
    running: dict[Any, int] = {}

    def submit_next() -> None:
        nxt = next(todo, None)
        if nxt is not None:
            running[remote.remote(fn, nxt[1])] = nxt[0]

    for _ in range(2 * cfg.workers):
        submit_next()
    while running:
        done, _ = ray.wait(list(running), num_returns=1)
        for ref in done:
            i = running.pop(ref)
            submit_next()
            bar.update(1)
            yield i, ray.get(ref)

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from sas_pipe import engine as engine_module
from sas_pipe.cliutil import engine_options
from sas_pipe.engine import Engine, EngineConfig, default_workers, iter_tasks, run_tasks
from sas_pipe.engine import usable_cores as REAL_USABLE_CORES  # before conftest pins it
from sas_pipe.errors import ConfigError, SasPipeError
from tests import _engine_tasks as tasks


@pytest.mark.parametrize(("workers", "fn"), [(1, tasks.square), (2, tasks.square),
                                             (2, tasks.slow_square)])   # here; in the pool
def test_local_results_come_back_in_item_order(workers, fn):
    out = run_tasks(fn, range(7), EngineConfig(workers=workers, progress=False))
    assert [o.item for o in out] == list(range(7))
    assert [o.result for o in out] == [i * i for i in range(7)]
    assert all(o.ok for o in out)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failing_item_does_not_stop_the_batch(workers):
    out = run_tasks(tasks.fails_on_three, range(5), EngineConfig(workers=workers, progress=False))
    assert [o.ok for o in out] == [True, True, True, False, True]
    assert out[3].error == "item 3 is bad"
    assert [o.result for o in out if o.ok] == [0, 1, 2, 4]


def test_bugs_are_not_swallowed():
    with pytest.raises(ZeroDivisionError):
        run_tasks(tasks.crashes, [1], EngineConfig(progress=False))


def test_iter_tasks_bounds_work_in_flight_and_covers_every_item():
    seen = sorted(i for i, _ in iter_tasks(tasks.square, list(range(20)),
                                           EngineConfig(workers=2, progress=False)))
    assert seen == list(range(20))


def test_bad_engine_settings_are_rejected():
    with pytest.raises(ConfigError, match="workers"):
        EngineConfig(workers=0)
    with pytest.raises(ConfigError, match="engine"):
        EngineConfig(engine="spark")
    with pytest.raises(ConfigError, match="workers"):
        EngineConfig(workers=True)


@pytest.fixture
def machine(monkeypatch):
    """Set the cores this process may use (its affinity) and the available memory (MiB)."""
    def set_(cores: int, memory_mb: float | None) -> None:
        # the real reading (the suite pins it to 1, tests/conftest.py), over a faked affinity
        monkeypatch.setattr(engine_module, "usable_cores", REAL_USABLE_CORES)
        monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(cores)),
                            raising=False)
        monkeypatch.setattr(engine_module, "available_memory_mb", lambda: memory_mb)
    return set_


def test_the_default_is_the_affinity_count_when_memory_is_ample(machine):
    machine(3, 1e6)
    assert EngineConfig().workers is None
    assert Engine(EngineConfig()).workers == 3
    assert Engine(EngineConfig(), worker_memory_mb=1280).workers == 3


def test_the_default_is_capped_by_the_available_memory(machine):
    machine(4, 2 * 1280 + 100)
    assert Engine(EngineConfig(), worker_memory_mb=1280).workers == 2
    assert Engine(EngineConfig()).workers == 4          # a stage whose workers need little
    machine(4, 500)
    assert Engine(EngineConfig(), worker_memory_mb=1280).workers == 1   # never none
    machine(4, None)                                     # memory unknown: the cores decide
    assert Engine(EngineConfig(), worker_memory_mb=1280).workers == 4


def test_a_number_given_stands_whatever_the_machine(machine):
    machine(4, 100)
    assert Engine(EngineConfig(workers=1), worker_memory_mb=1280).workers == 1
    assert Engine(EngineConfig(workers=3), worker_memory_mb=1280).workers == 3
    assert run_tasks(tasks.square, range(3), EngineConfig(workers=1, progress=False))[2].result == 4


def test_the_real_machine_readings_are_sane():
    assert 1 <= REAL_USABLE_CORES() <= (os.cpu_count() or 1)
    memory = engine_module.available_memory_mb()
    assert memory is None or memory > 0
    assert default_workers(1e12) == 1


def test_workers_option_defaults_to_the_engine_default_and_takes_one(machine):
    machine(3, 1e6)
    seen = []

    @click.command()
    @engine_options
    def cmd(engine: EngineConfig) -> None:
        seen.append(engine)

    assert CliRunner().invoke(cmd, []).exit_code == 0
    assert CliRunner().invoke(cmd, ["--workers", "1"]).exit_code == 0
    assert CliRunner().invoke(cmd, ["-w", "0"]).exit_code == 2
    assert [e.workers for e in seen] == [None, 1]
    assert Engine(seen[0]).workers == 3 and Engine(seen[1]).workers == 1


@pytest.mark.slow
def test_ray_engine_gives_the_local_results():
    ray = pytest.importorskip("ray")
    try:
        out = run_tasks(tasks.fails_on_three, range(5),
                        EngineConfig(workers=2, engine="ray", progress=False))
    finally:
        ray.shutdown()
    assert [o.result for o in out] == [0, 1, 2, None, 4]
    assert out[3].error == "item 3 is bad"


def test_missing_ray_says_how_to_install(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray":
            raise ImportError("no ray")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(SasPipeError, match=r"pip install 'sas-pipe\[ray\]'"):
        run_tasks(tasks.square, [1], EngineConfig(engine="ray", progress=False))


def test_cli_without_ray_fails_before_creating_anything(monkeypatch, tmp_path):
    import importlib.util

    from click.testing import CliRunner

    from sas_pipe.cli import main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "ray" else real(name, *a))
    result = CliRunner().invoke(main, ["record", str(tmp_path / "run"), "--demos", "1",
                                       "--engine", "ray"])
    assert result.exit_code != 0
    assert result.output.strip() == ("error: --engine ray needs Ray, which is not installed: "
                                      "pip install 'sas-pipe[ray]'")
    assert not (tmp_path / "run").exists()


def test_an_open_engine_keeps_its_workers_across_batches():
    """Two batches on one Engine run in the same worker processes (no second spawn)."""
    cfg = EngineConfig(workers=2, progress=False)
    with Engine(cfg) as engine:
        first = [o.result for o in run_tasks(tasks.slow_pid, range(4), engine, quick_here=True)]
        second = {o.result for o in run_tasks(tasks.pid, range(6), engine)}
        # which workers ran a batch's items is timing (one fast worker may take all six, and
        # the executor may start its second worker late): what must hold is that the workers
        # of both batches are processes of one pool of at most `workers`
        pool = set(engine._local_pool()._processes)
    # the first item ran here while the pool started (Engine._here_while_quick); none after it
    assert first[0] == os.getpid() and os.getpid() not in first[1:]
    assert set(first[1:]) | second <= pool and len(pool) <= cfg.workers


def test_quick_items_run_here_and_spawn_no_pool():
    with Engine(EngineConfig(workers=2, progress=False)) as engine:
        out = run_tasks(tasks.fails_on_three, range(5), engine, quick_here=True)
        assert engine._pool is None
    assert [o.result for o in out] == [0, 1, 2, None, 4]
    assert out[3].error == "item 3 is bad"
    assert {o.result for o in run_tasks(tasks.pid, range(3), EngineConfig(
        workers=2, progress=False), quick_here=True)} == {os.getpid()}
    # without quick_here every item runs in a worker (a crash there fails only its item)
    assert os.getpid() not in {o.result for o in run_tasks(tasks.pid, range(3), EngineConfig(
        workers=2, progress=False))}


def test_a_slow_item_starts_the_pool_while_it_runs():
    # 4 slow items on 2 workers: the first here, the second in the pool at once, then two
    # more in the pool; in about 2 item-times, not 4, and in item order
    t0 = time.perf_counter()
    out = run_tasks(tasks.slow_square, range(4), EngineConfig(workers=2, progress=False),
                    quick_here=True)
    wall = time.perf_counter() - t0
    assert [o.result for o in out] == [0, 1, 4, 9]
    per_item = engine_module.QUICK_S + 0.1
    assert wall < 4 * per_item + 1.5    # the spawned worker's imports: about a second


def _gone(pid: int) -> bool:
    """The process has exited (a zombie no one reaps counts as exited)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("preload", [(), ("json",)])   # spawned; forked by a fork server
def test_workers_end_when_their_stage_is_killed(preload):
    # a stage killed by a signal runs no cleanup: its workers must still not outlive it
    script = ("import time\nfrom sas_pipe.engine import Engine, EngineConfig, run_tasks\n"
              "from tests._engine_tasks import slow_pid\n"
              f"with Engine(EngineConfig(workers=2, progress=False), preload={preload!r}) as e:\n"
              "    print(run_tasks(slow_pid, [0, 1], e)[1].result, flush=True)\n"
              "    time.sleep(120)\n")
    stage = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                             cwd=Path(__file__).resolve().parents[1])
    worker = int(stage.stdout.readline())
    assert worker != stage.pid and not _gone(worker)
    stage.kill()
    stage.wait()
    deadline = time.monotonic() + 15
    while not _gone(worker) and time.monotonic() < deadline:
        time.sleep(0.2)
    gone = _gone(worker)
    if not gone:
        os.kill(worker, signal.SIGKILL)
    assert gone, "the worker outlived its killed stage"


def test_tasks_run_with_one_blas_thread_from_a_kept_controller():
    """Inside _call BLAS is limited to one thread and restored after; the library scan is
    made once, not once per item (it cost about 8 ms of system time per item)."""
    from threadpoolctl import threadpool_info

    def blas_threads() -> set[int]:
        return {lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"}

    before = blas_threads()
    with engine_module.single_thread_blas():
        assert blas_threads() <= {1}
        first = engine_module._CONTROLLER
    with engine_module.single_thread_blas():
        assert engine_module._CONTROLLER is first
    assert blas_threads() == before


def test_warm_starts_every_worker_before_the_first_batch():
    """Engine.warm spawns the pool's workers (importing a module) so that their start-up
    overlaps the stage's own; a batch then runs on them as usual. One worker: nothing."""
    with Engine(EngineConfig(workers=2, progress=False)) as eng:
        eng.warm("json")
        assert eng._pool is not None and len(eng._pool._processes) == 2
        assert [o.result for o in run_tasks(tasks.square, range(4), eng)] == [0, 1, 4, 9]
    with Engine(EngineConfig(workers=1, progress=False)) as eng:
        eng.warm("json")
        assert eng._pool is None


def test_release_lets_the_workers_go_and_leaving_waits_for_them():
    """Engine.release: the pool's workers are told to exit while the stage goes on (select
    writes its outputs meanwhile); leaving the Engine waits for them; no batch after it."""
    with Engine(EngineConfig(workers=2, progress=False)) as eng:
        assert [o.result for o in run_tasks(tasks.square, range(4), eng)] == [0, 1, 4, 9]
        procs = list(eng._pool._processes.values())
        eng.release()
        with pytest.raises(RuntimeError, match="release"):
            run_tasks(tasks.square, range(4), eng)
    assert procs and all(not p.is_alive() for p in procs)
    with Engine(EngineConfig(workers=1, progress=False)) as eng:
        eng.release()       # no pool: nothing to let go
        assert [o.result for o in run_tasks(tasks.square, range(3), eng)] == [0, 1, 4]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork server")
def test_preload_forks_the_workers_from_a_server_that_imported_it():
    """Engine(preload=...): the workers are forked from a fork server that imported the
    modules once (they are loaded before a worker's first item, and the worker's parent is
    the server, not the stage); the results are the spawned pool's. Without: spawned."""
    mod = "xml.dom.minidom"    # imported by neither a spawned worker nor the engine
    with Engine(EngineConfig(workers=2, progress=False), preload=(mod,)) as eng:
        eng.warm("json")
        out = run_tasks(tasks.loaded, [mod, mod], eng)
        assert [o.result[0] for o in out] == [True, True]
        assert all(o.result[1] != os.getpid() for o in out)
        assert [o.result for o in run_tasks(tasks.square, range(4), eng)] == [0, 1, 4, 9]
        procs = list(eng._pool._processes.values())
        eng.release()
    assert procs and all(not p.is_alive() for p in procs)
    with Engine(EngineConfig(workers=2, progress=False)) as eng:
        out = run_tasks(tasks.loaded, [mod, mod], eng)
        assert [o.result for o in out] == [(False, os.getpid())] * 2


@pytest.mark.parametrize("workers", [1, 2])
def test_submit_runs_one_item_beside_the_batches(workers):
    """Engine.submit: one item now, on the pool with workers (another process), else in a
    thread here; its Outcome through the future, a project error as data; batches go on."""
    with Engine(EngineConfig(workers=workers, progress=False)) as eng:
        fut = eng.submit(tasks.pid, None)
        bad = eng.submit(tasks.fails_on_three, 3)
        assert [o.result for o in run_tasks(tasks.square, range(3), eng)] == [0, 1, 4]
        assert (fut.result().result != os.getpid()) == (workers > 1)
        assert not bad.result().ok and bad.result().error == "item 3 is bad"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork server")
def test_the_fork_server_alone_exits_without_teardown():
    """sas_pipe.forkserver_exit arms its exit in the fork server that imported it first (the
    workers' parent) and nowhere else: imported by any other process it does nothing, so
    that process keeps its own exit code."""
    with Engine(EngineConfig(workers=2, progress=False), preload=("json",)) as eng:
        armed, parent = run_tasks(tasks.fork_server_exit_armed, [None], eng)[0].result
    assert armed == parent != os.getpid()
    code = "import sys, sas_pipe.forkserver_exit as m; print(m.ARMED_FOR); sys.exit(3)"
    here = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=False)
    assert (here.returncode, here.stdout.strip()) == (3, "None")


def test_an_item_is_not_sent_back_with_its_result():
    """A pool's worker returns the outcome without its item (the caller holds it and puts it
    back): the stage never unpickles its own inputs again (select's solve tasks carry a
    megabyte of statistics each)."""
    tasks.Unpickled.count = 0
    items = [tasks.Unpickled(i) for i in range(6)]
    out = run_tasks(tasks.x_of, items, EngineConfig(workers=2, progress=False))
    assert [o.result for o in out] == list(range(6))
    assert [o.item for o in out] == items      # the caller's own objects
    assert tasks.Unpickled.count == 0

"""The executors a sweep runs on, all behind ``concurrent.futures.Executor``.

- ``processes``: a local :class:`~concurrent.futures.ProcessPoolExecutor`
  (``--jobs N``, the default);
- ``dask.distributed`` on a :class:`~dask.distributed.LocalCluster` bound to
  the loopback interface (``--dask``);
- ``dask.distributed`` on an existing cluster (``--scheduler tcp://HOST:PORT``),
  through ``Client(address).get_executor()``.

Whatever the executor, the sweep submits the same top-level run function with
the same arguments, so the results are the same.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import select
import signal
import threading
import time
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass

from workshop_sim import __version__
from workshop_sim.core.errors import UserError

#: Seconds to wait for an existing Dask scheduler to answer.
CONNECT_TIMEOUT_S = 10


@dataclass
class ExecutorInfo:
    """What ``run.json`` records about the executor."""

    executor: str
    workers: int
    address: str | None = None

    def as_dict(self) -> dict[str, object]:
        return {"executor": self.executor, "workers": self.workers, "address": self.address}


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


#: Seconds between looks at whether the sweep's process is alive, where it cannot be waited on.
PARENT_POLL_S = 1.0


def _wait_for_exit(pid: int) -> None:
    """Return once process ``pid`` has ended (at once if it already has)."""
    try:
        handle = os.pidfd_open(pid)  # Linux: readable once the process has ended
    except ProcessLookupError:
        return
    except (AttributeError, OSError):  # another system, or pidfd refused: look now and then
        handle = None
    if handle is not None:
        select.select([handle], [], [])
        return
    while True:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        except PermissionError:  # it exists, under another user: keep looking
            pass
        time.sleep(PARENT_POLL_S)


def _exit_with(pid: int) -> None:
    _wait_for_exit(pid)
    os._exit(1)


def _start_worker(sweep_pid: int) -> None:
    # Ctrl-C (and a closed terminal's SIGHUP) go to the whole process group; only the sweep
    # itself handles them, and stops its workers.
    for name in ("SIGINT", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    # A worker of a sweep killed with SIGKILL would wait for work forever (its siblings hold
    # the queue open), and keep the forkserver and the resource tracker alive with it.
    threading.Thread(target=_exit_with, args=(sweep_pid,), daemon=True).start()


def stop_processes(executor: Executor) -> None:
    """Stop the worker processes of a process pool at once (its running runs are lost)."""
    for process in list(getattr(executor, "_processes", {}).values() or ()):
        with contextlib.suppress(Exception):
            process.terminate()


def _version() -> str:
    from workshop_sim import __version__ as v

    return v


@contextlib.contextmanager
def open_executor(
    jobs: int | None = None, dask: bool = False, scheduler: str | None = None
) -> Iterator[tuple[Executor, ExecutorInfo]]:
    """An executor and its description; everything it started is stopped on exit.

    Raises
    ------
    UserError
        When Dask is not installed or the scheduler cannot be reached.
    """
    if not dask and scheduler is None:
        workers = jobs or default_jobs()
        # forkserver: workers fork from a clean server that has imported the
        # simulator once, not from this process and its threads.
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["workshop_sim.sweep.worker", "workshop_sim.sim"])
        pool = ProcessPoolExecutor(
            workers, mp_context=context, initializer=_start_worker, initargs=(os.getpid(),)
        )
        try:
            yield pool, ExecutorInfo("processes", workers)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise UserError(
            "--dask/--scheduler: dask.distributed is not installed; "
            "pip install 'workshop-sim[dask]'"
        ) from None
    with contextlib.ExitStack() as stack:
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError) as exc:
                raise UserError(f"--scheduler: cannot reach {scheduler}: {exc}") from None
            stack.callback(client.close)
            info = ExecutorInfo("dask.distributed", 0, scheduler)
        else:
            workers = jobs or default_jobs()
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            stack.callback(cluster.close)
            client = Client(cluster)
            stack.callback(client.close)
            client.wait_for_workers(workers)
            info = ExecutorInfo("dask.distributed", workers, cluster.scheduler_address)
        versions = client.run(_version)
        info.workers = len(versions)
        if not versions:
            raise UserError(f"--scheduler: {scheduler} has no workers")
        other = sorted({v for v in versions.values() if v != __version__})
        if other:
            raise UserError(
                f"--scheduler: workers run workshop-sim {', '.join(other)}, "
                f"this is {__version__}; install the same version everywhere"
            )
        executor = client.get_executor(pure=False)
        try:
            yield executor, info
        finally:
            executor.shutdown(wait=False)

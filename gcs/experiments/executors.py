"""Executors: run the same function over tasks, in process, in a process pool, or on Dask.

Each executor's `run(fn, tasks)` yields `(task, record or exception)` as runs
finish, in completion order. Closing the iterator early (Ctrl-C, a stop after
K runs) cancels what has not started and stops what is running, so the caller
can store what finished and leave. A run that raises is yielded with its
exception, and the others go on; a pool that loses a worker process (killed,
out of memory) raises ExecutorBrokenError, since its remaining runs cannot finish.

Pool workers ignore SIGINT: Ctrl-C reaches the parent only, which decides
what to keep, instead of every worker dying with a traceback of its own.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from gcs.experiments.record import RunRecord
from gcs.experiments.task import RunTask

RunFn = Callable[[RunTask], RunRecord]
Finished = tuple[RunTask, RunRecord | BaseException]


class ExecutorBrokenError(RuntimeError):
    """The executor cannot finish its remaining runs (a worker process died)."""


class ExecutorError(RuntimeError):
    """The executor could not start (no Dask installed, cluster unreachable)."""


class Executor(Protocol):
    """Something that runs `fn` over tasks and yields results as they finish."""

    @property
    def description(self) -> str:
        """For the user: `2 processes`, `dask tcp://...`."""
        ...

    def run(self, fn: RunFn, tasks: Sequence[RunTask]) -> Generator[Finished, None, None]:
        """Yield (task, record or exception) per task, as they finish."""
        ...


class SerialExecutor:
    """Runs in the calling process, one after the other (debugging, profiling, tiny grids)."""

    @property
    def description(self) -> str:
        """For the user."""
        return "1 process (in process)"

    def run(self, fn: RunFn, tasks: Sequence[RunTask]) -> Generator[Finished, None, None]:
        """Yield each result in task order."""
        for task in tasks:
            try:
                record = fn(task)
            except Exception as exc:
                yield task, exc
            else:
                yield task, record


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _default_start_method() -> str:
    """On Linux, `fork` while this process runs no thread but the main one: the workers
    start at once, with the parent's imports and caches (a forkserver first starts an
    interpreter and imports the simulator). Otherwise `forkserver`: workers fork from a clean
    server process, never from a parent that runs threads (a Dask client, a live map),
    which `fork` can deadlock; macOS's system libraries are not fork-safe at all."""
    methods = multiprocessing.get_all_start_methods()
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "forkserver" if "forkserver" in methods else "spawn"


class ProcessExecutor:
    """A pool of `workers` processes on this machine."""

    def __init__(self, workers: int | None = None, *, start_method: str | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)
        self.start_method = start_method
        """None: `_default_start_method` when the pool starts."""

    @property
    def description(self) -> str:
        """For the user."""
        return f"{self.workers} process{'es' if self.workers != 1 else ''}"

    def run(self, fn: RunFn, tasks: Sequence[RunTask]) -> Generator[Finished, None, None]:
        """Submit every task at once; yield them as they finish."""
        if not tasks:
            return
        method = self.start_method or _default_start_method()
        ctx = multiprocessing.get_context(method)
        if method == "forkserver":
            ctx.set_forkserver_preload(["gcs.experiments.task"])  # import the simulator once
        pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(tasks)), mp_context=ctx, initializer=_ignore_sigint
        )
        futures: dict[Future[RunRecord], RunTask] = {pool.submit(fn, t): t for t in tasks}
        done = 0
        try:
            for fut in as_completed(futures):
                exc = fut.exception()
                if isinstance(exc, BrokenProcessPool):
                    raise ExecutorBrokenError(
                        "a worker process died (killed or out of memory); "
                        "the runs it had not finished were not stored"
                    ) from exc
                done += 1
                yield futures[fut], exc if exc is not None else fut.result()
        finally:
            if done < len(futures):
                _stop_pool(pool)
            else:
                pool.shutdown(wait=True)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel pending runs and stop running ones now, instead of waiting for them."""
    processes = list(getattr(pool, "_processes", {}).values())  # no public API before 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        if p.is_alive():
            p.terminate()
    for p in processes:
        p.join(timeout=5)


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ExecutorError(
            "--dask needs dask.distributed: pip install 'hlapf-gcs[dask]'"
        ) from None
    return distributed


class DaskExecutor:
    """Submits the same function to an existing `dask.distributed` scheduler.

    Workers need this package installed at the same version (checked per run).
    A worker that dies is replaced by the scheduler, which re-runs its tasks.
    """

    def __init__(self, address: str, *, connect_timeout_s: float = 10.0) -> None:
        self.address = address
        self.connect_timeout_s = connect_timeout_s
        self._distributed = _import_distributed()

    @property
    def description(self) -> str:
        """For the user."""
        return f"dask {self.address}"

    def connect(self) -> Any:
        """A client of the cluster (raises ExecutorError if it cannot be reached)."""
        try:
            return self._distributed.Client(
                self.address, timeout=f"{self.connect_timeout_s}s", set_as_default=False
            )
        except (OSError, TimeoutError) as exc:
            raise ExecutorError(
                f"--dask {self.address}: cannot connect to the scheduler ({exc})"
            ) from None

    def run(self, fn: RunFn, tasks: Sequence[RunTask]) -> Generator[Finished, None, None]:
        """Submit every task; yield them as the cluster finishes them."""
        if not tasks:
            return
        client = self.connect()
        futures: dict[Any, RunTask] = {}
        try:
            for t in tasks:
                # the run id as key: a task resubmitted by a resumed client is the same task
                futures[client.submit(fn, t, key=f"hlapf-run-{t.run_id}", pure=False)] = t
            for fut in self._distributed.as_completed(list(futures), loop=client.loop):
                task = futures[fut]
                if fut.status == "error":
                    yield task, fut.exception()
                elif fut.status == "cancelled":
                    raise ExecutorBrokenError(f"dask cancelled run {task.run_id}")
                else:
                    yield task, fut.result()
                fut.release()
        finally:
            pending = [f for f in futures if not f.done()]
            if pending:
                client.cancel(pending)
            client.close()


def make_executor(*, workers: int | None = None, dask: str | None = None) -> Executor:
    """The executor the options ask for: Dask, in process (1 worker) or a process pool."""
    if dask:
        return DaskExecutor(dask)
    n = workers or os.cpu_count() or 1
    if n == 1:
        return SerialExecutor()
    return ProcessExecutor(n)

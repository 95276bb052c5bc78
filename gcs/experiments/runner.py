"""Run the runs a store does not have yet: progress, clean stop, nothing finished lost.

`run_grid` skips every run id already stored, hands the rest to an executor
and appends each record to the store the moment it arrives, so stopping at
any point (Ctrl-C, `max_new_runs`, a dead worker) loses at most the runs in
flight, and running the same grid again resumes where it stopped. Runs that
raise are reported and not stored; the next invocation retries them.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from gcs.experiments.executors import Executor, ExecutorBrokenError, RunFn
from gcs.experiments.grid import RunSpec, unique_runs
from gcs.experiments.store import RunStore
from gcs.experiments.task import RunTask, run_one


@dataclass(frozen=True, kw_only=True)
class RunFailure:
    """A run that raised."""

    run_id: str
    """Its id."""
    setting: str
    """Key of its (first) setting."""
    seed: int
    """Its seed."""
    error: str
    """Traceback text (the worker's, for a pool or Dask)."""


@dataclass(kw_only=True)
class RunOutcome:
    """What one invocation of `run_grid` did."""

    total: int
    """Distinct runs in the grid."""
    already_stored: int
    """Of those, found in the store at the start."""
    computed: int = 0
    """Runs finished and stored by this invocation."""
    failures: list[RunFailure] = field(default_factory=list)
    """Runs that raised."""
    interrupted: bool = False
    """Stopped by Ctrl-C."""
    broken: str | None = None
    """Why the executor broke down, if it did."""
    stopped_early: bool = False
    """Stopped after `max_new_runs` as asked."""
    elapsed_s: float = 0.0
    """Wall time of this invocation."""
    compute_s: float = 0.0
    """Sum of the simulation times of the runs computed now."""

    @property
    def stored(self) -> int:
        """Runs of the grid now in the store."""
        return self.already_stored + self.computed

    @property
    def complete(self) -> bool:
        """Every run of the grid is stored."""
        return self.stored == self.total


class _CtrlC:
    """Ctrl-C (SIGINT) as KeyboardInterrupt, except while a record is stored and counted.

    Python runs a signal's handler in the main thread, between two bytecodes,
    whichever thread the kernel delivered the signal to. So a handler that,
    inside `held()`, only notes the signal and raises it at the end of the block
    makes "stored and counted, or neither" exact. (Blocking SIGINT in the main
    thread with `pthread_sigmask` is not: the kernel then delivers it to another
    thread, a process pool's manager thread, and Python still runs the handler
    in the main thread, between the store's write and the count.)

    Installed for the duration of `installed()` in the main thread only. A
    SIGINT the process was started ignoring (`nohup`, `cmd &` in a script) stays
    ignored, as POSIX asks of programs that catch it.
    """

    def __init__(self) -> None:
        self._held = False
        self._pending = False

    def _handler(self, signum: int, frame: object) -> None:
        if self._held:
            self._pending = True
            return
        raise KeyboardInterrupt

    @contextmanager
    def installed(self) -> Iterator[None]:
        """Our handler in place of the default one for the block."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        previous = signal.getsignal(signal.SIGINT)
        if previous is signal.SIG_IGN:
            yield
            return
        signal.signal(signal.SIGINT, self._handler)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, previous)

    @contextmanager
    def held(self) -> Iterator[None]:
        """A Ctrl-C during the block takes effect (KeyboardInterrupt) when it ends."""
        self._held = True
        try:
            yield
        finally:
            self._held = False
        if self._pending:
            self._pending = False
            raise KeyboardInterrupt


def progress_enabled(quiet: bool) -> bool:
    """A bar only for a person watching: not with --quiet, not into a file or pipe."""
    return not quiet and sys.stderr.isatty()


class _Bar(tqdm):  # type: ignore[misc]
    """tqdm without its monitor thread (a thread would make the pool start by forkserver,
    `executors._default_start_method`); a bar that stalls refreshes at its next update."""

    monitor_interval = 0


def run_grid(
    runs: Sequence[RunSpec],
    store: RunStore,
    executor: Executor,
    *,
    max_new_runs: int | None = None,
    progress: bool = False,
    description: str = "runs",
    fn: RunFn = run_one,
    on_record: Callable[[int], None] | None = None,
) -> RunOutcome:
    """Compute the runs of `runs` missing from `store` and store each as it finishes.

    `fn` is `run_one` except in tests that need a run to misbehave. Ctrl-C is
    caught: the outcome says `interrupted` and the caller decides the exit.
    """
    t0 = time.perf_counter()
    distinct = unique_runs(list(runs))
    todo = [r for r in distinct if r.run_id not in store]
    outcome = RunOutcome(total=len(distinct), already_stored=len(distinct) - len(todo))
    if max_new_runs is not None and len(todo) > max_new_runs:
        todo = todo[:max_new_runs]
        outcome.stopped_early = True
    by_id = {r.run_id: r for r in todo}
    bar = _Bar(
        total=outcome.total,
        initial=outcome.already_stored,
        desc=description,
        unit="run",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
        smoothing=0.1,
    )
    ctrl_c = _CtrlC()
    with ctrl_c.installed():
        results = executor.run(fn, [RunTask.of(r) for r in todo])
        try:
            for task, value in results:
                if isinstance(value, BaseException):
                    spec = by_id[task.run_id]
                    outcome.failures.append(
                        RunFailure(
                            run_id=task.run_id,
                            setting=spec.setting.key,
                            seed=task.seed,
                            error="".join(traceback.format_exception(value)).rstrip(),
                        )
                    )
                    continue
                with ctrl_c.held():  # a record is stored and counted, or neither
                    store.append(value)
                    outcome.computed += 1
                    outcome.compute_s += value.wall_time_s
                bar.update(1)
                if on_record is not None:
                    on_record(outcome.computed)
        except KeyboardInterrupt:
            outcome.interrupted = True
        except ExecutorBrokenError as exc:
            outcome.broken = str(exc)
        finally:
            try:
                with ctrl_c.held():  # a second Ctrl-C does not cut the clean-up short
                    results.close()  # cancels what has not finished
            except KeyboardInterrupt:
                outcome.interrupted = True
            bar.close()
            outcome.elapsed_s = time.perf_counter() - t0
    return outcome


def outcome_lines(outcome: RunOutcome, where: Path) -> list[str]:
    """What happened, for stderr (`where` is the runs file): counts, failures, how to resume."""
    lines = []
    if outcome.interrupted:
        lines.append(
            f"interrupted: {outcome.stored} of {outcome.total} runs are stored in {where} "
            f"({outcome.computed} new); re-run the same command to resume"
        )
    elif outcome.broken:
        lines.append(
            f"stopped: {outcome.broken}; {outcome.stored} of {outcome.total} runs are stored in "
            f"{where}; re-run the same command to resume"
        )
    elif outcome.stopped_early:
        lines.append(
            f"stopped after {outcome.computed} new runs as asked: {outcome.stored} of "
            f"{outcome.total} stored in {where}; re-run to continue"
        )
    elif outcome.computed == 0 and not outcome.failures:
        lines.append(f"all {outcome.total} runs were already stored in {where}; nothing to compute")
    else:
        rate = outcome.computed / outcome.elapsed_s if outcome.elapsed_s > 0 else 0.0
        lines.append(
            f"{outcome.computed} runs computed in {outcome.elapsed_s:.1f} s ({rate:.2f} runs/s), "
            f"{outcome.already_stored} already stored; {outcome.stored} of {outcome.total} "
            f"in {where}"
        )
    if outcome.failures:
        first = outcome.failures[0]
        lines.append(
            f"{len(outcome.failures)} runs failed and were not stored (re-running retries them); "
            f"first: {first.setting} seed {first.seed}:\n{first.error}"
        )
    return lines

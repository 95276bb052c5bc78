"""Resuming: a stopped or broken run, run again, ends byte-for-byte like an uninterrupted one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Generator, Sequence
from pathlib import Path

import pytest

from gcs.experiments import GridSpec, RunStore, RunTask, expand_grid, run_grid, run_one
from gcs.experiments.executors import (
    Finished,
    ProcessExecutor,
    RunFn,
    SerialExecutor,
    _default_start_method,
)
from gcs.experiments.record import RunRecord
from protocol.states import Planner

Runner = Callable[..., bytes]


@pytest.mark.parametrize("start_method", ["fork", "forkserver"])
def test_serial_and_process_pool_give_identical_results(
    tmp_path: Path, small_spec: GridSpec, run_small: Runner, start_method: str
) -> None:
    serial = run_small(small_spec, tmp_path / "serial", SerialExecutor())
    pool = run_small(small_spec, tmp_path / "pool", ProcessExecutor(2, start_method=start_method))
    assert serial == pool
    assert serial.count(b"\n") == 7
    assert (tmp_path / "serial" / "curves.npz").read_bytes() == (
        tmp_path / "pool" / "curves.npz"
    ).read_bytes()


def test_the_pool_forks_unless_a_thread_runs() -> None:
    code = "from gcs.experiments.executors import _default_start_method as m; print(m())"
    alone = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert alone.stdout.strip() == "fork"  # a fresh process: the main thread only
    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()
    try:
        assert _default_start_method() == "forkserver"
    finally:
        stop.set()
        other.join()


class _SeesThreads(SerialExecutor):
    """Runs the tasks in process, noting the threads alive when the pool would start."""

    def __init__(self) -> None:
        self.threads: list[str] = []

    def run(self, fn: RunFn, tasks: Sequence[RunTask]) -> Generator[Finished, None, None]:
        self.threads = [t.name for t in threading.enumerate()]
        return super().run(fn, tasks)


@pytest.mark.parametrize("progress", [False, True])
def test_run_grid_starts_no_thread_before_the_pool(
    tmp_path: Path, small_spec: GridSpec, progress: bool
) -> None:
    seen = _SeesThreads()
    before = [t.name for t in threading.enumerate()]  # earlier tests may have left some
    with RunStore(tmp_path / "res") as store:
        outcome = run_grid(expand_grid(small_spec).runs(), store, seen, progress=progress)
    assert outcome.complete and seen.threads == before  # no tqdm monitor


def test_stop_early_then_resume_equals_an_uninterrupted_run(
    tmp_path: Path, small_spec: GridSpec, run_small: Runner
) -> None:
    whole = run_small(small_spec, tmp_path / "whole", ProcessExecutor(2))
    out = tmp_path / "resumed"
    grid = expand_grid(small_spec)
    with RunStore(out) as store:
        first = run_grid(grid.runs(), store, ProcessExecutor(2), max_new_runs=2)
    assert first.stopped_early and first.computed == 2 and not first.complete
    with RunStore(out) as store:
        second = run_grid(grid.runs(), store, ProcessExecutor(2))
    assert second.already_stored == 2 and second.computed == 4 and second.complete
    assert run_small(small_spec, out, ProcessExecutor(2)) == whole


def test_a_changed_grid_adds_only_the_missing_runs(
    tmp_path: Path, small_spec: GridSpec, run_small: Runner
) -> None:
    out = tmp_path / "res"
    run_small(small_spec, out, SerialExecutor())
    bigger = GridSpec(
        **{**small_spec.__dict__, "planners": (Planner.IAPF, Planner.HL_APF, Planner.HAPF_ACO)}
    )
    with RunStore(out) as store:
        outcome = run_grid(expand_grid(bigger).runs(), store, SerialExecutor())
    assert (outcome.already_stored, outcome.computed) == (6, 3)


def _kill_worker_on_seed_6(task: RunTask) -> RunRecord:
    """A worker dies (like `kill -9` or the OOM killer) on one run."""
    if task.seed == 6:
        os.kill(os.getpid(), signal.SIGKILL)
    return run_one(task)


def test_a_killed_worker_stops_cleanly_and_the_rerun_completes(
    tmp_path: Path, small_spec: GridSpec, run_small: Runner
) -> None:
    whole = run_small(small_spec, tmp_path / "whole", SerialExecutor())
    out = tmp_path / "killed"
    grid = expand_grid(small_spec)
    with RunStore(out) as store:
        broken = run_grid(
            grid.runs(), store, ProcessExecutor(2, start_method="fork"), fn=_kill_worker_on_seed_6
        )
    assert broken.broken and "worker process died" in broken.broken
    assert not broken.complete
    assert run_small(small_spec, out, ProcessExecutor(2)) == whole


def _fail_on_seed_7(task: RunTask) -> RunRecord:
    if task.seed == 7:
        raise RuntimeError("planner bug")
    return run_one(task)


def test_a_run_that_raises_is_reported_and_retried_later(
    tmp_path: Path, small_spec: GridSpec
) -> None:
    grid = expand_grid(small_spec)
    with RunStore(tmp_path) as store:
        outcome = run_grid(grid.runs(), store, SerialExecutor(), fn=_fail_on_seed_7)
        assert outcome.computed == 4 and len(outcome.failures) == 2
        assert "planner bug" in outcome.failures[0].error
        again = run_grid(grid.runs(), store, SerialExecutor())
        assert again.computed == 2 and again.complete


class _InterruptedStore(RunStore):
    """A store that gets Ctrl-C while it writes its second record (after the write)."""

    def append(self, record: RunRecord) -> None:
        super().append(record)
        if len(self) == 2:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler runs here, in the main thread, mid-block


def test_ctrl_c_while_a_record_is_stored_counts_it(tmp_path: Path, small_spec: GridSpec) -> None:
    """Stored and counted, or neither: the interrupt message's count is the file's.

    Another thread is running (as a process pool's manager thread is), so a
    SIGINT the main thread blocks would be delivered to it and still handled
    in the main thread: only a handler that holds the interrupt keeps the count.
    """
    idle = threading.Event()
    other = threading.Thread(target=idle.wait, daemon=True)
    other.start()
    grid = expand_grid(small_spec)
    try:
        with _InterruptedStore(tmp_path) as store:
            outcome = run_grid(grid.runs(), store, SerialExecutor())
    finally:
        idle.set()
    assert outcome.interrupted
    lines = (tmp_path / "runs.jsonl").read_bytes().count(b"\n")
    assert outcome.stored == outcome.computed == lines == 2
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back

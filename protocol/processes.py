"""Processes that stop cleanly: the stop signals, and children that die with their parent.

A mission is several processes (`gcs serve` starts `vehicles spawn`, which
starts one `vehicles run` per vehicle or group). Each of them stops on the
same three signals, whatever sent them: SIGINT (Ctrl-C), SIGTERM (a
supervisor) and SIGHUP (the terminal was closed). And each child is started
with Linux's parent-death signal, so that a parent that dies without
stopping them (SIGKILL, a crash) takes them along: no orphan keeps flying.

A stop is prompt even when the process is busy: `stop_on_signals` handles the
signals with Python's own handler, which runs between two bytecodes of the
main thread whatever it is doing (an asyncio handler waits until the running
coroutine yields, and a vehicle that is still building its codec or its
mission does not yield for seconds on a loaded machine), asks the event loop
to stop cleanly, and exits the process outright if that has not happened
within a deadline.

A signal the process was started ignoring stays ignored, as Python leaves an
ignored SIGINT alone: `nohup gcs serve ... &` keeps flying when its terminal
closes (SIGHUP), and a background job of a script (SIGINT ignored) stops on
SIGTERM only.
"""

from __future__ import annotations

import asyncio
import ctypes
import os
import signal
import threading
from collections.abc import Callable

STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""What stops a mission's process: Ctrl-C, a supervisor, a closed terminal."""

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int | None = None) -> Callable[[], None]:
    """A `preexec_fn` that asks Linux to SIGTERM the child when its parent dies.

    `parent_pid` (default: the caller's pid) closes the race of a parent that
    dies between the fork and the request: the child then exits at once.
    Elsewhere than Linux it does nothing.
    """
    parent = os.getpid() if parent_pid is None else parent_pid

    def preexec() -> None:  # pragma: no cover - runs in the child, between fork and exec
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
        except (OSError, AttributeError):
            return
        if os.getppid() != parent:
            os._exit(1)

    return preexec


def signal_name(signum: int) -> str:
    """'SIGTERM' for 15."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def stop_on_signals(
    loop: asyncio.AbstractEventLoop, stop: Callable[[int], None], *, deadline_s: float
) -> Callable[[], None]:
    """On SIGINT, SIGTERM or SIGHUP: `stop(signum)` in `loop`, and `os._exit` after `deadline_s`.

    `stop` runs once, at the first signal, in the loop's thread; the exit
    code of an outright exit is 128 + the signal. A signal that is ignored
    (SIG_IGN: `nohup`, a script's background job) is left ignored. Returns a
    function that puts the previous handlers back and calls the deadline off
    (a clean stop is done). Main thread only (Python's rule).
    """
    previous = {
        signum: signal.getsignal(signum)
        for signum in STOP_SIGNALS
        if signal.getsignal(signum) is not signal.SIG_IGN
    }
    timers: list[threading.Timer] = []

    def handler(signum: int, frame: object) -> None:
        if timers:
            return
        timer = threading.Timer(deadline_s, os._exit, args=(128 + signum,))
        timer.daemon = True
        timers.append(timer)
        timer.start()
        loop.call_soon_threadsafe(stop, signum)

    for signum in previous:
        signal.signal(signum, handler)

    def restore() -> None:
        for timer in timers:
            timer.cancel()
        for signum, old in previous.items():
            signal.signal(signum, old)

    return restore

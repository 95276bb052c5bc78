"""Starting one of our own programs by forking this interpreter instead of executing it.

`gcs serve --spawn` starts `vehicles spawn`, which starts `vehicles run`: three
interpreters one after the other, each importing numpy, the MAVLink codec and
the scenario before the first vehicle speaks (0.4-0.6 s of the 10-vehicle
mission's 1.4 s). A forked child has all that already: it runs the program's
console-script entry point (`importlib.metadata`, the same function the
script on PATH runs) with its arguments, in a new process with its own pid,
socket and event loop, speaking MAVLink over UDP as an executed one does.

It forks only where that is safe: on Linux, with `os.pidfd_open` (the parent
waits for the child on the event loop, without a watcher thread), while the
process runs no thread but its main one (a fork copies one thread; a lock
held by another would never be released in the child), and when the program
is installed beside this interpreter. Else the caller executes the command.

The child (`_child`): the parent's signal handlers and wake-up descriptor are
reset (a signal must not reach the parent's event loop through a shared
pipe), it is put in a session of its own if asked, dies with its parent
(`protocol.processes.die_with_parent`), gets its standard streams, names
itself (`/proc/PID/comm`, e.g. "vehicles run": ps and the benchmarks tell it
from its parent, whose command line it keeps) and ends with `os._exit`, never
returning into the parent's frames.

Before each fork every object the garbage collector tracks is frozen
(`gc.freeze`, CPython's advice for a fork without exec): the parent's
modules, scenario and tables, shared with the child page by page, are then
never walked by either side's collector. Unfrozen, the child's first full
collection (a vehicle process has one a few hundred steps into a mission)
walked every object it inherited, touching each, so copying every page of
them (in the middle of the steps), and the ground station's walked them
again; frozen, the collections see only what came after. What is
frozen is still freed when its last reference goes; only a reference cycle
made before the fork stays.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import functools
import gc
import importlib
import os
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from importlib import metadata

from protocol.processes import STOP_SIGNALS, die_with_parent

_PR_SET_NAME = 15


def can_fork(script: str) -> bool:
    """A child running `script` may be forked from this process now."""
    return (
        sys.platform.startswith("linux")
        and hasattr(os, "pidfd_open")
        and threading.active_count() == 1
        and _entry_point(script) is not None
    )


def preload(script: str) -> None:
    """Import what a forked `script` runs on, once, here: its entry point's module and
    whatever that module's ``preload()`` imports."""
    entry = _entry_point(script)
    if entry is None:
        return
    warm = getattr(importlib.import_module(entry.module), "preload", None)
    if callable(warm):
        warm()


@functools.cache
def _entry_point(script: str) -> metadata.EntryPoint | None:
    """`script`'s console-script entry point, if this interpreter's installation has it.

    Looked up once a process (a scan of every installed distribution's metadata), and a
    forked child inherits the answer: an installation does not change under a running
    mission."""
    found = metadata.entry_points(group="console_scripts", name=script)
    return next(iter(found), None)


class ForkedProcess:
    """A forked child: its pid, exit status and signals, as `asyncio.subprocess.Process`."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None
        self._exited: asyncio.Future[int] = asyncio.get_running_loop().create_future()
        self._pidfd = os.pidfd_open(pid)
        asyncio.get_running_loop().add_reader(self._pidfd, self._reap)

    def _reap(self) -> None:
        """The pidfd is readable: the child exited; collect its status."""
        pid, status = os.waitpid(self.pid, os.WNOHANG)
        if pid == 0:  # pragma: no cover - readable means exited
            return
        asyncio.get_running_loop().remove_reader(self._pidfd)
        os.close(self._pidfd)
        self.returncode = os.waitstatus_to_exitcode(status)
        self._exited.set_result(self.returncode)

    async def wait(self) -> int:
        """Wait until the child has exited; its exit status (-N: killed by signal N)."""
        return await asyncio.shield(self._exited)

    def send_signal(self, sig: int) -> None:
        """Send `sig` to the child while it runs."""
        if self.returncode is None:
            os.kill(self.pid, sig)


def fork_program(
    script: str,
    args: Sequence[str],
    *,
    name: str,
    session: bool,
    output_fd: int | None,
) -> ForkedProcess:
    """Fork a child that runs console script `script` with `args`; `can_fork(script)` first.

    Its stdin is /dev/null, its stdout and stderr `output_fd` (None: ours).
    `name` is its /proc comm (15 bytes at most are kept)."""
    entry = _entry_point(script)
    assert entry is not None
    for stream in (sys.stdout, sys.stderr):  # nothing of ours buffered twice
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    parent = os.getpid()
    gc.freeze()  # the collectors leave what both share alone (above)
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child; its coverage is its program's
        _child(entry.load, [script, *args], name, session, output_fd, parent)
    return ForkedProcess(pid)


def _child(
    load: Callable[[], Callable[[], object]],
    argv: list[str],
    name: str,
    session: bool,
    output_fd: int | None,
    parent: int,
) -> None:  # pragma: no cover - runs in the forked child
    code = 1
    try:
        signal.set_wakeup_fd(-1)
        for signum in STOP_SIGNALS:
            if signal.getsignal(signum) is not signal.SIG_IGN:
                signal.signal(signum, signal.SIG_DFL)
        asyncio.set_event_loop_policy(None)  # a fresh policy: no loop of the parent's
        if session:
            os.setsid()
        die_with_parent(parent)()
        null = os.open(os.devnull, os.O_RDWR)
        os.dup2(null, 0)
        if output_fd is not None:
            os.dup2(output_fd, 1)
            os.dup2(output_fd, 2)
            # ours may write elsewhere than descriptors 1 and 2 (a test's capture)
            sys.stdout = open(1, "w", buffering=1, closefd=False)  # noqa: SIM115
            sys.stderr = open(2, "w", buffering=1, closefd=False)  # noqa: SIM115
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None).prctl(_PR_SET_NAME, name.encode()[:15], 0, 0, 0)
        sys.argv = argv
        load()()  # the console script's function: it exits (SystemExit or os._exit)
        code = 0
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
    except BaseException:
        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        os._exit(code)

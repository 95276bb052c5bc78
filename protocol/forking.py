"""Starting one of our own programs by forking this interpreter instead of executing it.

`gcs serve --spawn` starts `vehicles spawn`, which starts `vehicles run`: three
interpreters one after the other, each importing numpy, the MAVLink codec and
the scenario before the first vehicle speaks (0.4-0.6 s of the 10-vehicle
mission's 1.4 s). A forked child has all that already: it runs the program's
console-script entry point (the function the script on PATH runs, read from
that script, else from the installation's metadata) with its arguments, in a
new process with its own pid, socket and event loop, speaking MAVLink over UDP
as an executed one does.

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

A child may also be forked before its arguments are known (`prefork`): it
imports what its program runs on (the entry module's ``preload()``) while the
parent goes on with its own start, then waits on a socket until `Preforked.launch`
sends its arguments and the descriptor of its output. `gcs serve --spawn` forks
its `vehicles spawn` so, first thing: the two start-ups, the station's and the
vehicles', then run side by side on two cores instead of one after the other.
A child never launched ends when the parent's end of the socket closes
(`Preforked.abandon`, the parent's exit) or with its parent.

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
import json
import os
import re
import signal
import socket
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple, NoReturn

from protocol import collector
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


class EntryPoint(NamedTuple):
    """A console script's function: ``from module import attr``."""

    module: str
    attr: str

    def load(self) -> Callable[[], object]:
        """Import the module; the function."""
        function: Callable[[], object] = getattr(importlib.import_module(self.module), self.attr)
        return function


_SCRIPT_MAX_BYTES = 4096
_SCRIPT_IMPORT = re.compile(r"^from ([A-Za-z_][\w.]*) import ([A-Za-z_]\w*)[ \t]*$", re.MULTILINE)


def script_entry(path: Path) -> EntryPoint | None:
    """The function console script `path` runs, read from the script itself: the one
    ``from MODULE import FUNCTION`` that installers (pip, uv) write, whose ``FUNCTION()``
    the script exits with; None for any other file."""
    try:
        with path.open("rb") as script:
            text = script.read(_SCRIPT_MAX_BYTES + 1).decode()
    except (OSError, UnicodeDecodeError):
        return None
    found = _SCRIPT_IMPORT.findall(text)
    if len(text) > _SCRIPT_MAX_BYTES or not text.startswith("#!") or len(found) != 1:
        return None
    module, attr = found[0]
    if not re.search(rf"sys\.exit\(\s*{attr}\(\)\s*\)", text):
        return None
    return EntryPoint(module, attr)


@functools.cache
def _entry_point(script: str) -> EntryPoint | None:
    """`script`'s console-script entry point, if this interpreter's installation has it.

    Read from the script beside this interpreter (`script_entry`: what the script on
    PATH runs), else looked up in the installation's metadata (a scan of every
    installed distribution's, and importlib.metadata's import, a part of a process's
    start), once a process; a forked child inherits the answer: an installation does
    not change under a running mission."""
    beside = script_entry(script_beside(script))
    if beside is not None:
        return beside
    from importlib import metadata

    found = next(iter(metadata.entry_points(group="console_scripts", name=script)), None)
    return None if found is None else EntryPoint(found.module, found.attr)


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
    def body() -> int:
        _detach(session, parent)
        _run(load, argv, name, output_fd)
        return 0

    _as_child(body)


def _as_child(body: Callable[[], int]) -> NoReturn:  # pragma: no cover - in the child
    """Run a child's `body` and end the process with its exit code (a program's SystemExit
    its code, anything else raised 1 and its traceback), never returning to the frames it
    was forked in."""
    code = 1
    try:
        code = body()
    except SystemExit as stop:
        code = _exit_code(stop)
    except BaseException:
        traceback.print_exc()
    finally:
        _flush_and_exit(code)


def _detach(session: bool, parent: int) -> None:  # pragma: no cover - in the child
    """The child's own process: the parent's signal handlers and wake-up descriptor reset, in
    a session of its own if asked, dying with `parent`, stdin /dev/null."""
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
    os.close(null)


def _run(
    load: Callable[[], Callable[[], object]] | None,
    argv: list[str],
    name: str,
    output_fd: int | None,
) -> None:  # pragma: no cover - in the child
    """The program: its output to `output_fd` (None: as it is), named `name`, `argv` its
    arguments; the console script's function (`load`), or with None the script executed."""
    if output_fd is not None:
        os.dup2(output_fd, 1)
        os.dup2(output_fd, 2)
        # ours may write elsewhere than descriptors 1 and 2 (a test's capture)
        sys.stdout = open(1, "w", buffering=1, closefd=False)  # noqa: SIM115
        sys.stderr = open(2, "w", buffering=1, closefd=False)  # noqa: SIM115
    if load is None:
        os.execv(argv[0], argv)
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).prctl(_PR_SET_NAME, name.encode()[:15], 0, 0, 0)
    sys.argv = argv
    load()()  # the console script's function: it exits (SystemExit or os._exit)


def _exit_code(stop: SystemExit) -> int:
    return stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)


def _flush_and_exit(code: int) -> NoReturn:  # pragma: no cover - in the child
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    os._exit(code)


def script_beside(script: str) -> Path:
    """Where console script `script` of this interpreter's installation is."""
    return Path(sys.executable).with_name(script)


def can_prefork(script: str) -> bool:
    """A child that runs `script` later (`prefork`) may be forked from this process now: as
    `can_fork`, but the script need only be beside this interpreter (its entry point is
    looked up in the child, which executes the script if it has none)."""
    return (
        sys.platform.startswith("linux")
        and hasattr(os, "pidfd_open")
        and threading.active_count() == 1
        and script_beside(script).is_file()
    )


_LAUNCH_MAX_BYTES = 1 << 16
"""The largest launch message: a command line's arguments, as JSON."""


class Preforked:
    """A child forked before its arguments are known, waiting for them (`prefork`).

    `launch` sends them, with the descriptor its output goes to, and from then on
    it is a `ForkedProcess` running the program. `abandon` ends a child that was
    never launched (it also ends on its own once this side's end of the socket
    closes, and with its parent)."""

    def __init__(self, script: str, pid: int, sock: socket.socket) -> None:
        self.script = script
        self.pid = pid
        self._sock: socket.socket | None = sock

    def launch(self, args: Sequence[str], *, output_fd: int | None) -> ForkedProcess:
        """Run the program with `args` (in the running event loop), its stdout and stderr
        `output_fd` (None: ours). OSError if the child is gone (it died in its preload):
        then it is collected, and the caller starts the program another way."""
        assert self._sock is not None, "launched or abandoned already"
        message = json.dumps(list(args)).encode()
        if len(message) > _LAUNCH_MAX_BYTES:
            raise ValueError(f"{self.script}'s arguments are {len(message)} bytes as JSON")
        sock, self._sock = self._sock, None
        try:
            socket.send_fds(sock, [message], [] if output_fd is None else [output_fd])
        except OSError:
            self._end()
            raise
        finally:
            sock.close()
        return ForkedProcess(self.pid)

    def abandon(self) -> None:
        """End the child if it was never launched, and collect it."""
        if self._sock is None:
            return
        self._sock.close()
        self._sock = None
        self._end()

    def _end(self) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signal.SIGKILL)
        with contextlib.suppress(ChildProcessError):
            os.waitpid(self.pid, 0)


def prefork(script: str, *, name: str, session: bool) -> Preforked | None:
    """Fork now a child that will run console script `script` once `Preforked.launch` gives
    it its arguments; None where `can_prefork(script)` is false (the caller then starts it
    as it would have).

    The child imports what the program runs on (its entry point's module's
    ``preload()``) while this process goes on with its own start: the two
    start-ups run side by side instead of one after the other. It is named
    `name` at once, and is in a session of its own with `session`."""
    if not can_prefork(script):
        return None
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    parent = os.getpid()
    gc.freeze()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        ours.close()
        _waiting_child(script, theirs, name, session, parent)
    theirs.close()
    return Preforked(script, pid, ours)


def _waiting_child(
    script: str, sock: socket.socket, name: str, session: bool, parent: int
) -> None:  # pragma: no cover - runs in the preforked child
    def body() -> int:
        _detach(session, parent)
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None).prctl(_PR_SET_NAME, name.encode()[:15], 0, 0, 0)
        entry = _entry_point(script)
        # a failure is the program's to report: it imports the same when it runs
        with contextlib.suppress(Exception), collector.paused():
            preload(script)
        message, fds, _, _ = socket.recv_fds(sock, _LAUNCH_MAX_BYTES, 1)
        sock.close()
        if not message:  # the parent closed its end without a launch: nothing to run
            return 0
        argv = [script, *json.loads(message)]
        if entry is None:
            argv[0] = str(script_beside(script))
        _run(None if entry is None else entry.load, argv, name, fds[0] if fds else None)
        return 0

    _as_child(body)

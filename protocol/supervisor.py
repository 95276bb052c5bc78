"""One supervisor for the child processes of a mission: started to die with us, stopped together.

`gcs serve --spawn` starts one `vehicles spawn` child in a session of its
own (so that its process group holds every vehicle it starts); `vehicles
spawn` starts one `vehicles run` per group of vehicles. Both do it with a
`Supervisor`:

- every child is started with the parent-death signal
  (`protocol.processes.die_with_parent`): a parent killed outright (SIGKILL,
  a crash) takes its children along, so no orphan keeps flying;
- `stop` sends SIGTERM to every running child (to the whole process group of
  a child with a session of its own), waits up to `STOP_GRACE_S` for all of
  them (and their groups) to be gone, and SIGKILLs what is left: every
  process of a mission is gone within 2 s of a stop signal.

Why one module: the two supervisors had each their own grace period and
their own idea of when a child is gone; the rules above are the mission's,
not a caller's.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import signal
from collections.abc import Sequence
from pathlib import Path
from typing import IO

from protocol.forking import ForkedProcess, Preforked, can_fork, fork_program
from protocol.processes import die_with_parent, signal_name

_log = logging.getLogger("protocol.supervisor")

STOP_GRACE_S = 1.5
"""How long children get to exit after SIGTERM before SIGKILL: every process of a mission is
gone within 2 s of a stop."""

_POLL_S = 0.05
"""How often a stop looks whether a child's process group is gone."""


def describe_exit(returncode: int) -> str:
    """'exited with status 3' or 'killed by SIGKILL'."""
    if returncode < 0:
        return f"killed by {signal_name(-returncode)}"
    return f"exited with status {returncode}"


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - a reused id of someone else's group
        return False
    return True


class Child:
    """A started child process (with ``session``, also every process it starts)."""

    def __init__(
        self, process: asyncio.subprocess.Process | ForkedProcess, *, name: str, session: bool
    ) -> None:
        self.process = process
        self.name = name
        """What the child is, for the log."""
        self.session = session
        """The child leads a session (and process group) of its own; a stop reaches the group."""
        self.exit: asyncio.Task[int] = asyncio.ensure_future(process.wait())
        """Done when the child itself has exited, with its exit status."""

    @property
    def pid(self) -> int:
        """The child's pid (with ``session``, its process group's id too)."""
        return self.process.pid

    @property
    def returncode(self) -> int | None:
        """Its exit status once it has exited (-N: killed by signal N), else None."""
        return self.process.returncode

    async def wait(self) -> int:
        """Wait until the child itself has exited; its exit status."""
        return await asyncio.shield(self.exit)

    def alive(self) -> bool:
        """The child, or with ``session`` any process of its group, still runs."""
        if self.session:
            return _group_alive(self.pid)
        return self.returncode is None

    def signal(self, sig: signal.Signals) -> None:
        """Send ``sig`` to the child (to its process group with ``session``), if still there."""
        with contextlib.suppress(ProcessLookupError, PermissionError):
            if self.session:
                os.killpg(self.pid, sig)
            elif self.returncode is None:
                self.process.send_signal(sig)


def _fork(
    program: tuple[str, Sequence[str]],
    *,
    session: bool,
    out: int | IO[bytes] | None,
    preforked: Preforked | None = None,
) -> ForkedProcess:
    """`program` forked (`protocol.forking`), named "SCRIPT SUBCOMMAND", its output `out`
    (None: ours; an int: discarded); `preforked`: launched in that child, forked earlier."""
    script, args = program

    def fork(output_fd: int | None) -> ForkedProcess:
        if preforked is not None:
            return preforked.launch(args, output_fd=output_fd)
        name = " ".join([script, *args[:1]])
        return fork_program(script, args, name=name, session=session, output_fd=output_fd)

    if out is None:
        return fork(None)
    if isinstance(out, int):
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            return fork(null)
        finally:
            os.close(null)
    return fork(out.fileno())


def _launch(
    program: tuple[str, Sequence[str]],
    preforked: Preforked,
    *,
    session: bool,
    out: int | IO[bytes] | None,
    name: str,
) -> ForkedProcess | None:
    """`program` launched in `preforked`; None if that child is gone (it died before)."""
    assert preforked.script == program[0], (preforked.script, program[0])
    try:
        return _fork(program, session=session, out=out, preforked=preforked)
    except OSError as exc:
        _log.warning("%s, forked ahead, is gone (%s): starting it now", name, exc)
        return None


async def _start(
    command: Sequence[str],
    program: tuple[str, Sequence[str]] | None,
    *,
    session: bool,
    out: int | IO[bytes] | None,
) -> asyncio.subprocess.Process | ForkedProcess:
    """`program` forked where `protocol.forking.can_fork` allows it, else `command` executed."""
    if program is not None and can_fork(program[0]):
        return _fork(program, session=session, out=out)
    return await asyncio.create_subprocess_exec(
        *command,
        stdin=asyncio.subprocess.DEVNULL,
        stdout=out,
        stderr=out,
        start_new_session=session,
        preexec_fn=die_with_parent(),
    )


class Supervisor:
    """The children of one process: `start` them, learn which `exited`, `stop` them all."""

    def __init__(self, *, grace_s: float = STOP_GRACE_S) -> None:
        self.grace_s = grace_s
        """SIGTERM to SIGKILL, in seconds."""
        self.running: list[Child] = []
        """The children started and not yet seen to exit by `exited` or `stop`."""

    async def start(
        self,
        command: Sequence[str],
        *,
        name: str,
        session: bool = False,
        log_path: Path | None = None,
        inherit_output: bool = False,
        program: tuple[str, Sequence[str]] | None = None,
        preforked: Preforked | None = None,
    ) -> Child:
        """Start ``command``, dying with us: its stdout and stderr appended to ``log_path``, or
        ours with ``inherit_output``, else discarded; with ``session`` in a session of its own.

        ``program``: (console script, arguments) that ``command`` runs; the child is forked
        from this interpreter instead where `protocol.forking.can_fork` allows it; or launched
        in ``preforked``, a child forked for it earlier (`protocol.forking.prefork`, with the
        same ``session``), which then runs ``program``."""
        out: int | IO[bytes] | None = None if inherit_output else asyncio.subprocess.DEVNULL
        log_file = None
        if log_path is not None:
            log_path.parent.mkdir(parents=True, exist_ok=True)
            log_file = out = log_path.open("ab")
        try:
            process: asyncio.subprocess.Process | ForkedProcess | None = None
            if program is not None and preforked is not None:
                process = _launch(program, preforked, session=session, out=out, name=name)
            if process is None:
                process = await _start(command, program, session=session, out=out)
        finally:
            if log_file is not None:
                log_file.close()  # the child holds its own descriptor
        child = Child(process, name=name, session=session)
        self.running.append(child)
        return child

    async def exited(self, stop: asyncio.Event) -> Child | None:
        """The next running child to exit on its own, or None once ``stop`` is set (or none
        runs)."""
        while self.running and not stop.is_set():
            exits = {child.exit: child for child in self.running}
            stopped = asyncio.ensure_future(stop.wait())
            try:
                done, _ = await asyncio.wait({*exits, stopped}, return_when=asyncio.FIRST_COMPLETED)
            finally:
                stopped.cancel()
            for task, child in exits.items():
                if task in done:
                    self.running.remove(child)
                    return child
        return None

    async def stop(self) -> list[Child]:
        """SIGTERM every running child, SIGKILL what is left after the grace period; the
        children it stopped, exited (their `returncode` says how)."""
        children, self.running = self.running, []
        for child in children:
            child.signal(signal.SIGTERM)
        if not children:
            return children
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.grace_s
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._wait_all(children), timeout=self.grace_s)
        # the children of a session's leader may outlive it: wait for the whole group
        while any(child.alive() for child in children) and loop.time() < deadline:
            await asyncio.sleep(_POLL_S)
        for child in children:
            if child.alive():
                _log.warning(
                    "%s (pid %d) did not stop within %g s of SIGTERM: killing it",
                    child.name,
                    child.pid,
                    self.grace_s,
                )
                child.signal(signal.SIGKILL)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._wait_all(children), timeout=self.grace_s)
        return children

    @staticmethod
    async def _wait_all(children: Sequence[Child]) -> None:
        await asyncio.gather(*(child.wait() for child in children))

"""Commands with acknowledgement and retry, awaited from asyncio.

`protocol.command.CommandManager` is the sans-I/O machine (one transaction per
target system, component and command; resends with back-off). This module is
its driver for the server: `run` submits a command and awaits its outcome, the
station feeds every COMMAND_ACK to `receive`, and `timers` is the background
task that lets time pass. A command to a vehicle whose link is lost is
abandoned (`abandon`): its awaiter gets None at once instead of waiting out
every retry, which matters in lockstep where the next tick waits on it.

The server's timed waits on an event (the commands', the parameters', the
set-up's, the step loop's) go through `wait_event` here.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Sequence

from protocol.codec import MavlinkMessage
from protocol.command import CommandDone, CommandManager, CommandOutcome, CommandRequest
from protocol.sansio import RetryPolicy, Send

SendFn = Callable[[int, MavlinkMessage], None]
"""Send a message to one system id."""


MAX_IN_FLIGHT = 64
"""Commands awaiting their acknowledgement at once; more wait their turn. A swarm's
take-off is thousands of commands: sent all at once, their acknowledgements would
arrive in one burst and overflow the socket's receive buffer, and the resends, all due
together, would do it again."""


async def wait_event(event: asyncio.Event, timeout_s: float) -> bool:
    """Wait until `event` is set or `timeout_s` passed; True if it was set.

    Without losing a cancellation: Python 3.11's `asyncio.wait_for` returns the
    inner result when the awaited future completes in the same loop iteration
    as a cancellation, and the cancellation is gone: a mission told to abort
    (by an operator, or by the spawned vehicles' exit) would carry on until its
    next deadline. `asyncio.timeout` has no such race.
    """
    if event.is_set():
        return True
    if timeout_s <= 0:
        return False
    try:
        async with asyncio.timeout(timeout_s):
            await event.wait()
    except TimeoutError:
        return False
    return True


class Commander:
    """Every command in flight from the ground station, by (system, component, command)."""

    def __init__(
        self,
        send: SendFn,
        *,
        policy: RetryPolicy,
        source_system: int,
        source_component: int,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._send = send
        self._clock = clock
        self._manager = CommandManager(
            policy=policy, source_system=source_system, source_component=source_component
        )
        self._waiters: dict[tuple[int, int, int], asyncio.Future[CommandDone | None]] = {}
        self._changed = asyncio.Event()
        self._window = asyncio.Semaphore(MAX_IN_FLIGHT)

    async def run(self, request: CommandRequest) -> CommandDone | None:
        """Send `request` (once fewer than `MAX_IN_FLIGHT` are) and await its outcome; None
        when its vehicle was abandoned."""
        async with self._window:
            return await self._run(request)

    async def _run(self, request: CommandRequest) -> CommandDone | None:
        key = (request.target_system, request.target_component, request.command)
        future: asyncio.Future[CommandDone | None] = asyncio.get_running_loop().create_future()
        previous = self._waiters.pop(key, None)
        self._waiters[key] = future
        self._execute(self._manager.submit(request, self._clock()))
        if previous is not None and not previous.done():  # superseded but not reported
            previous.set_result(None)
        self._changed.set()
        return await future

    def receive(self, msg: MavlinkMessage, source: int | None = None) -> None:
        """Feed a COMMAND_ACK (anything else is ignored) from vehicle key `source`."""
        self._execute(self._manager.receive(msg, self._clock(), source))

    def abandon(self, sysid: int) -> None:
        """Stop waiting for every command to `sysid` (its link was lost)."""
        for key, future in list(self._waiters.items()):
            if key[0] == sysid:
                del self._waiters[key]
                if not future.done():
                    future.set_result(None)

    async def timers(self) -> None:
        """Background task: resend and time out at the manager's deadlines."""
        while True:
            deadline = self._manager.deadline_s
            self._changed.clear()
            if deadline is None:
                await self._changed.wait()
                continue
            if await wait_event(self._changed, deadline - self._clock()):
                continue
            self._execute(self._manager.poll(self._clock()))

    def _execute(self, actions: Sequence[object]) -> None:
        for action in actions:
            if isinstance(action, Send):
                self._send(action.target_system, action.message)
            elif isinstance(action, CommandDone):
                r = action.request
                future = self._waiters.get((r.target_system, r.target_component, r.command))
                if future is None or future.done():
                    continue
                # A SUPERSEDED outcome belongs to the old transaction, whose
                # waiter `run` already answered; never give it to the new one.
                if action.outcome is CommandOutcome.SUPERSEDED:
                    continue
                del self._waiters[(r.target_system, r.target_component, r.command)]
                future.set_result(action)

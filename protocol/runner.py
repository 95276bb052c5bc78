"""Run the sans-I/O state machines over a real ``MavlinkLink``.

Two pieces, because a server and a script need different things:

- ``execute(link, actions)``: send the ``Send`` actions and return the rest.
  A ground-station server that dispatches every received message from one
  receive loop calls this after feeding a machine.
- ``drive(link, party, done=...)``: own the link's receive side until the
  machine is done, feeding it messages and the monotonic clock. For scripts,
  tools and tests, where nothing else reads the link meanwhile.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Sequence

from protocol.link import MavlinkLink
from protocol.loopback import Party
from protocol.sansio import Send


def execute(link: MavlinkLink, actions: Sequence[object]) -> list[object]:
    """Send the ``Send`` actions over ``link``; return the other actions in order.

    A udpout link sends to its remote; a udpin link to the address last seen
    for the action's ``target_system`` (counted as unroutable if none yet).
    """
    results: list[object] = []
    for action in actions:
        if not isinstance(action, Send):
            results.append(action)
        elif link.remote_address is not None:
            link.send(action.message)
        else:
            link.send_to_system(action.target_system, action.message)
    return results


async def drive(
    link: MavlinkLink,
    party: Party,
    *,
    done: Callable[[], bool],
    initial: Sequence[object] = (),
    clock: Callable[[], float] = time.monotonic,
    idle_poll_s: float = 0.5,
) -> list[object]:
    """Feed ``party`` from ``link`` until ``done()``; return its non-Send actions.

    ``initial`` are actions already produced (e.g. by ``start``). With no
    deadline, the party is still polled every ``idle_poll_s``.
    """
    results = execute(link, initial)
    while not done():
        deadline = party.deadline_s
        wait_s = idle_poll_s if deadline is None else max(0.0, deadline - clock())
        try:
            async with asyncio.timeout(wait_s):  # wait_for (3.11) can drop a cancellation
                received = await link.recv()
        except TimeoutError:
            results.extend(execute(link, party.poll(clock())))
            continue
        results.extend(execute(link, party.receive(received.message, clock())))
        results.extend(execute(link, party.poll(clock())))
    return results

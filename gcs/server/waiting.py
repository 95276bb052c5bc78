"""Wait for an event with a timeout, without losing a cancellation.

Python 3.11's `asyncio.wait_for` returns the inner result when the awaited
future completes in the same loop iteration as a cancellation, and the
cancellation is gone: a mission told to abort (by an operator, or by the
spawned vehicles' exit) would carry on until its next deadline. `asyncio.timeout` has no
such race, so every timed wait of the server goes through here.
"""

from __future__ import annotations

import asyncio


async def wait_event(event: asyncio.Event, timeout_s: float) -> bool:
    """Wait until `event` is set or `timeout_s` passed; True if it was set."""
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

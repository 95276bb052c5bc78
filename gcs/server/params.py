"""Parameters the vehicles answered with PARAM_VALUE, for the set-up to read.

The station files every PARAM_VALUE here (`heard`); a set-up phase asks with
PARAM_REQUEST_READ and awaits the value (`wait`). The latest value of each
(system id, name) is kept, so a value heard before the question is an
answer too.
"""

from __future__ import annotations

import asyncio

from gcs.server.commands import wait_event


class ParamValues:
    """The latest PARAM_VALUE of each (system id, parameter name)."""

    def __init__(self) -> None:
        self._values: dict[tuple[int, str], float] = {}
        self._changed = asyncio.Event()

    def heard(self, sysid: int, name: str, value: float) -> None:
        """A PARAM_VALUE from `sysid`."""
        self._values[(sysid, name)] = value
        self._changed.set()

    def get(self, sysid: int, name: str) -> float | None:
        """The value heard last, if any."""
        return self._values.get((sysid, name))

    async def wait(self, sysid: int, name: str, timeout_s: float) -> float | None:
        """The value once heard, waiting at most `timeout_s`; None if it did not come."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while (value := self.get(sysid, name)) is None:
            left_s = deadline - loop.time()
            if left_s <= 0:
                return None
            self._changed.clear()
            await wait_event(self._changed, left_s)
        return value

"""Serving a finished mission until the user stops it (`gcs replay`, `gcs simulate --web`,
`gcs serve --web-linger`)."""

from __future__ import annotations

import asyncio
import contextlib
import signal
import socket
from collections.abc import Callable

from gcs.web.address import WebAddress
from gcs.web.history import MissionHistory
from gcs.web.server import WebServer, WebStats


async def until_stopped(duration_s: float | None = None) -> None:
    """Return after `duration_s` (None: never), or at Ctrl-C or SIGTERM, whichever is first."""
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    signals = (signal.SIGINT, signal.SIGTERM)
    for sig in signals:
        loop.add_signal_handler(sig, stop.set)
    try:
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), duration_s)
    finally:
        for sig in signals:
            loop.remove_signal_handler(sig)


async def serve_finished(
    history: MissionHistory,
    address: WebAddress,
    *,
    announce: Callable[[str], None],
    duration_s: float | None = None,
    sock: socket.socket | None = None,
) -> WebStats:
    """Serve `history` on `address` (or the socket bound to it) until stopped; `announce` is
    told the page's URL. Raises WebOpenError when the port cannot be opened.
    """
    async with WebServer(history, address, sock=sock) as server:
        announce(server.url())
        await until_stopped(duration_s)
    return server.stats

"""The page's HTTP and WebSocket server (aiohttp), in the mission's own asyncio loop.

Routes:

    GET  /                       the page (gcs/web/static/index.html)
    GET  /static/...             its script, style and the vendored uPlot
    GET  /ws                     WebSocket: the mission, then updates
    GET  /api/step/{k}           the heavy part of step k (heat layer, sub-areas), for the slider
    POST /api/command/{name}     an operator command (only with --web-control and its token)

Each page has one sender task. It sends the mission, then waits for the
history to change and sends one update holding every step recorded since its
last one, the heavy part of the newest step only, the status and the live
vehicle list; then it rests `min_interval_s` (at most 5 updates a second by
default). A page that reads slowly holds only its own task, blocked in the
socket's flow control: the steps recorded meanwhile go in its next update, so
its intermediate frames are dropped and no step is (a bounded outbox of one
pending update per page). Nothing the mission does waits for a page.

The server answers only requests naming it in their Host header (the bound
address, or localhost for a loopback one), so that a web site cannot read the
mission through a DNS rebinding; commands need the bearer token printed on
the command line.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import secrets
import socket
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import TracebackType

from aiohttp import WSMsgType, web

from gcs.mqtt.errors import CommandError
from gcs.web.address import WebAddress, bind_web, is_loopback, is_wildcard
from gcs.web.control import WEB_COMMANDS, WebControl
from gcs.web.history import MissionHistory

_log = logging.getLogger("gcs.web")

Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]

STATIC_DIR = Path(str(resources.files("gcs.web") / "static"))
"""The page's files, shipped in the package."""

MAX_COMMAND_BYTES = 16_384
"""Larger request bodies are refused (the MQTT bridge's limit)."""

UPDATE_INTERVAL_S = 0.2
"""A page gets at most one update this often (5 a second): a lockstep run records steps far
faster than anyone watches, and each update costs the browser a redraw of the map."""

CLOSE_WAIT_S = 1.0
"""At the end, how long a page may take to answer the close, and a request to finish."""

COMMAND_WAIT_S = 60.0
"""How long a command request waits for the next step boundary before it is told so."""

_CSP = (
    "default-src 'self'; img-src 'self' data: blob:; style-src 'self'; "
    "connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'"
)
"""Content-Security-Policy: the page runs only its own files, talks only to this server."""


@dataclass(slots=True)
class WebStats:
    """What the server counted."""

    pages: int = 0
    """WebSocket connections accepted."""
    updates: int = 0
    """Updates sent, over all pages."""
    coalesced_steps: int = 0
    """Steps that reached a page in an update with later ones (their frames dropped)."""
    refused_hosts: int = 0
    """Requests refused for their Host header."""


class WebServer:
    """Serves `history` to browsers; an async context manager around the listening socket."""

    def __init__(
        self,
        history: MissionHistory,
        address: WebAddress,
        *,
        control: WebControl | None = None,
        token: str | None = None,
        min_interval_s: float = UPDATE_INTERVAL_S,
        sock: socket.socket | None = None,
    ) -> None:
        """`sock`: a socket `bind_web` bound already (so a taken port is told before a run)."""
        if control is not None and not token:
            raise ValueError("WebServer: control needs a token")
        self.history = history
        self.address = address
        self.control = control
        self.token = token
        self.min_interval_s = min_interval_s
        self.stats = WebStats()
        self.bound: WebAddress | None = None
        """The address listened on (the real port when 0 was asked for)."""
        self._runner: web.AppRunner | None = None
        self._pages: dict[web.WebSocketResponse, int] = {}
        """Each open page -> the history version its last update showed."""
        self._closing = False
        self._ticker: asyncio.Task[None] | None = None
        self._sock = sock

    # --- life cycle -----------------------------------------------------------------

    async def __aenter__(self) -> WebServer:
        await self.start()
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()

    async def start(self) -> WebAddress:
        """Bind and listen (raises WebOpenError); return the bound address."""
        sock = self._sock or bind_web(self.address)
        app = web.Application(
            middlewares=[self._check_host, self._headers], client_max_size=MAX_COMMAND_BYTES
        )
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._websocket)
        app.router.add_get("/api/step/{step}", self._step)
        app.router.add_post("/api/command/{name}", self._command)
        app.router.add_static("/static/", STATIC_DIR, show_index=False, follow_symlinks=False)
        self._runner = web.AppRunner(
            app, access_log=None, handle_signals=False, shutdown_timeout=CLOSE_WAIT_S
        )
        await self._runner.setup()
        site = web.SockSite(self._runner, sock)
        await site.start()
        host, port = sock.getsockname()[:2]
        self.bound = WebAddress(host=str(host), port=int(port))
        if self.history.fleet is not None or self.history.status in ("waiting", "running"):
            self._ticker = asyncio.create_task(self._tick(), name="web-fleet-ticker")
        return self.bound

    def url(self) -> str:
        """The page's address (with the token in the fragment when commands are on)."""
        b = self.bound or self.address
        host = "127.0.0.1" if b.host == "0.0.0.0" else ("::1" if b.host == "::" else b.host)
        shown = WebAddress(host=host, port=b.port)
        return f"http://{shown}/" + ("" if self.token is None else f"#token={self.token}")

    async def close(self, *, flush_s: float = 2.0) -> None:
        """Let every page receive the last state (for at most `flush_s`), then stop."""
        if self._runner is None:
            return
        if self._ticker is not None:
            self._ticker.cancel()
        self.history.touch()
        loop = asyncio.get_running_loop()
        give_up = loop.time() + flush_s
        while any(v < self.history.version for v in self._pages.values()):
            if loop.time() >= give_up:
                break
            await asyncio.sleep(0.02)
        self._closing = True
        await asyncio.gather(
            *(
                asyncio.wait_for(ws.close(code=1001, message=b"mission over"), CLOSE_WAIT_S)
                for ws in list(self._pages)
            ),
            return_exceptions=True,  # a stalled page does not answer: it is dropped
        )
        await self._runner.cleanup()
        self._runner = None

    async def _tick(self) -> None:
        """Wake the pages once a second while nothing else does (discovery, a pause)."""
        while True:
            await asyncio.sleep(1.0)
            if self.history.fleet is not None:
                self.history.touch()

    # --- middlewares ------------------------------------------------------------------

    @web.middleware
    async def _check_host(self, request: web.Request, handler: Handler) -> web.StreamResponse:
        if not self._host_allowed(request.host):
            self.stats.refused_hosts += 1
            return web.Response(status=421, text="this server answers to its own address only\n")
        return await handler(request)

    def _host_allowed(self, host: str) -> bool:
        b = self.bound
        if b is None or is_wildcard(b.host):
            return True
        names = {str(b), f"{b.host}:{b.port}"}
        if is_loopback(b.host):
            names |= {f"localhost:{b.port}", f"127.0.0.1:{b.port}", f"[::1]:{b.port}"}
        return host in names

    @web.middleware
    async def _headers(self, request: web.Request, handler: Handler) -> web.StreamResponse:
        response = await handler(request)
        response.headers.setdefault("Content-Security-Policy", _CSP)
        response.headers.setdefault("X-Content-Type-Options", "nosniff")
        response.headers.setdefault("Referrer-Policy", "no-referrer")
        response.headers.setdefault("Cache-Control", "no-cache")
        return response

    # --- handlers ---------------------------------------------------------------------

    async def _index(self, request: web.Request) -> web.StreamResponse:
        return web.FileResponse(STATIC_DIR / "index.html")

    async def _step(self, request: web.Request) -> web.StreamResponse:
        try:
            step = int(request.match_info["step"])
            if step < 0:
                raise IndexError(step)
            body = self.history.heavy(step)
        except (ValueError, IndexError):
            raise web.HTTPNotFound(text=f"no step {request.match_info['step']} yet\n") from None
        return web.Response(text=body, content_type="application/json")

    async def _command(self, request: web.Request) -> web.StreamResponse:
        if self.control is None or self.token is None:
            return _json_error(403, "read-only: start gcs serve with --web-control for commands")
        given = request.headers.get("Authorization", "")
        if not (
            given.startswith("Bearer ")
            and secrets.compare_digest(given[7:].strip().encode(), self.token.encode())
        ):
            return _json_error(401, "a valid token is needed (the URL gcs serve printed)")
        name = request.match_info["name"]
        if name not in WEB_COMMANDS:
            return _json_error(
                404, f"unknown command {name!r} (the page offers: {', '.join(WEB_COMMANDS)})"
            )
        try:
            payload = await request.read()
        except web.HTTPRequestEntityTooLarge:
            return _json_error(413, f"payload: larger than {MAX_COMMAND_BYTES} bytes")
        try:
            action = self.control.parse(name, payload)
        except CommandError as exc:
            return _json_error(400, exc.reason)
        future = self.control.submit(action)
        try:
            outcome = await asyncio.wait_for(asyncio.shield(future), COMMAND_WAIT_S)
        except TimeoutError:
            return _json_error(504, f"no step boundary within {COMMAND_WAIT_S:g} s; still queued")
        if outcome.error is not None:
            return _json_error(409, outcome.error)
        return web.json_response({"ok": True, "applied_at_step": outcome.applied_at_step})

    async def _websocket(self, request: web.Request) -> web.StreamResponse:
        ws = web.WebSocketResponse(heartbeat=20.0, max_msg_size=4096, compress=False)
        await ws.prepare(request)
        self.stats.pages += 1
        self._pages[ws] = -1
        event = self.history.subscribe()
        sender = asyncio.create_task(self._send_loop(ws, event), name="web-page-sender")
        try:
            async for msg in ws:  # the page sends nothing we act on; this notices it leave
                if msg.type is WSMsgType.ERROR:
                    break
        finally:
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await sender
            self.history.unsubscribe(event)
            self._pages.pop(ws, None)
        return ws

    async def _send_loop(self, ws: web.WebSocketResponse, event: asyncio.Event) -> None:
        history = self.history
        try:
            await ws.send_str(history.mission_message())
            sent = 0
            while not self._closing:
                await event.wait()
                event.clear()
                version = self.history.version
                steps = history.steps
                message = history.update_message(sent)
                await ws.send_str(message)  # blocks this page only, in flow control
                self.stats.updates += 1
                self.stats.coalesced_steps += max(0, steps - sent - 1)
                sent = steps
                self._pages[ws] = version
                await asyncio.sleep(self.min_interval_s)
        except (ConnectionError, RuntimeError):
            return  # the page went away


def _json_error(status: int, reason: str) -> web.Response:
    body = json.dumps({"ok": False, "error": reason})
    return web.Response(status=status, text=body, content_type="application/json")

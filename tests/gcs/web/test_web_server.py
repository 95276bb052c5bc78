"""gcs.web.server over real loopback sockets: pages get every step, slow ones drop frames only.

A real aiohttp client plays the browser; a raw TCP socket that completes the
WebSocket handshake and then never reads plays a stalled one.
"""

from __future__ import annotations

import asyncio
import base64
import dataclasses
import json
import os
import socket
import time
from typing import Any

import aiohttp
import pytest
from webhelp import empty_history

from gcs.mqtt.info import MissionInfo
from gcs.result import RunResult
from gcs.web.address import WebAddress, bind_web, parse_web_address
from gcs.web.control import WebControl
from gcs.web.errors import WebOpenError
from gcs.web.history import MissionHistory
from gcs.web.replay import Recorder
from gcs.web.server import WebServer

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]

LOOPBACK = WebAddress(host="127.0.0.1", port=0)


async def read_until(ws: aiohttp.ClientWebSocketResponse, steps: int) -> list[dict[str, Any]]:
    """Updates until `steps` steps have arrived (the mission message first)."""
    mission = json.loads((await ws.receive(timeout=10)).data)
    assert mission["type"] == "mission"
    updates, got = [], 0
    while got < steps:
        update = json.loads((await ws.receive(timeout=10)).data)
        assert update["type"] == "update"
        updates.append(update)
        got += len(update["steps"])
    return updates


def steps_of(updates: list[dict[str, Any]]) -> list[int]:
    return [r["step"] for u in updates for r in u["steps"]]


def stalled_page(port: int) -> socket.socket:
    """A WebSocket client that shakes hands and never reads again (a frozen browser tab)."""
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall(
        (
            f"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
        ).encode()
    )
    assert b"101" in s.recv(200)
    return s


def test_every_page_gets_every_step_once_and_a_stalled_one_holds_nobody(
    recorded: tuple[Recorder, RunResult],
) -> None:
    recorder, _ = recorded
    n = len(recorder.views)

    async def body() -> None:
        history = empty_history(recorder)
        async with WebServer(history, LOOPBACK, min_interval_s=0.05) as server:
            assert server.bound is not None
            port = server.bound.port
            stalled = await asyncio.to_thread(stalled_page, port)
            async with aiohttp.ClientSession() as http:
                fast = await http.ws_connect(f"http://127.0.0.1:{port}/ws")
                slow = await http.ws_connect(f"http://127.0.0.1:{port}/ws")
                await asyncio.sleep(0.2)
                worst_s = 0.0
                for view in recorder.views:  # a step every 5 ms, as a fast lockstep flies
                    t0 = time.perf_counter()
                    history.append(view)
                    worst_s = max(worst_s, time.perf_counter() - t0)
                    await asyncio.sleep(0.005)
                history.finish({"done": True})
                fast_updates = await read_until(fast, n)

                async def slow_reader() -> list[dict[str, Any]]:
                    await asyncio.sleep(0.5)  # it was busy while the steps came
                    return await read_until(slow, n)

                slow_updates = await slow_reader()
                assert steps_of(fast_updates) == list(range(n))
                assert steps_of(slow_updates) == list(range(n))
                assert len(fast_updates) < n / 2  # at most 20 a second: frames dropped, steps not
                assert worst_s < 0.01  # recording a step never waited for a page
                await fast.close()
                await slow.close()
            t0 = time.perf_counter()
        assert time.perf_counter() - t0 < 5  # closing does not hang on the stalled page
        stalled.close()
        assert server.stats.coalesced_steps > 0 and server.stats.pages == 3

    asyncio.run(body())


def test_the_page_files_and_the_steps_are_served(recorded: tuple[Recorder, RunResult]) -> None:
    recorder, _ = recorded

    async def body() -> None:
        history = empty_history(recorder)
        for view in recorder.views[:10]:
            history.append(view)
        async with WebServer(history, LOOPBACK) as server, aiohttp.ClientSession() as http:
            base = server.url()
            async with http.get(base) as r:
                assert r.status == 200
                assert "HL-APF live map" in await r.text()
                csp = r.headers["Content-Security-Policy"]
                assert "default-src 'self'" in csp and "connect-src 'self'" in csp
            for path in ("static/app.js", "static/style.css", "static/vendor/uPlot.iife.min.js"):
                async with http.get(base + path) as r:
                    assert r.status == 200, path
            async with http.get(base + "api/step/7") as r:
                heavy = await r.json()
                assert heavy["step"] == 7
                assert base64.b64decode(heavy["layer"]) == recorder.views[7].layer
            for missing in ("api/step/10", "api/step/-1", "api/step/x", "static/../frames.py"):
                async with http.get(base + missing) as r:
                    assert r.status == 404, missing

    asyncio.run(body())


def test_a_foreign_host_header_is_refused(recorded: tuple[Recorder, RunResult]) -> None:
    """A DNS-rebinding site reaches 127.0.0.1 under its own name: it gets nothing."""
    recorder, _ = recorded

    async def body() -> None:
        async with (
            WebServer(empty_history(recorder), LOOPBACK) as server,
            aiohttp.ClientSession() as http,
        ):
            assert server.bound is not None
            port = server.bound.port
            async with http.get(f"http://127.0.0.1:{port}/", headers={"Host": "evil.test"}) as r:
                assert r.status == 421
            for host in (f"localhost:{port}", f"127.0.0.1:{port}"):
                async with http.get(f"http://127.0.0.1:{port}/", headers={"Host": host}) as r:
                    assert r.status == 200, host
            assert server.stats.refused_hosts == 1

    asyncio.run(body())


def control_history(recorder: Recorder) -> tuple[MissionHistory, WebControl]:
    log = recorder.log
    assert log is not None
    info = MissionInfo(mission_id=9, scenario=log.scenario, planner=log.planner, seed=log.seed)
    return empty_history(recorder, control=True), WebControl(info)


def test_commands_need_control_and_the_token(recorded: tuple[Recorder, RunResult]) -> None:
    recorder, _ = recorded

    async def post(http: aiohttp.ClientSession, url: str, token: str | None, body: str) -> Any:
        headers = {} if token is None else {"Authorization": f"Bearer {token}"}
        async with http.post(url, data=body, headers=headers) as r:
            return r.status, await r.json()

    async def body() -> None:
        async with aiohttp.ClientSession() as http:
            async with WebServer(empty_history(recorder), LOOPBACK) as server:
                status, said = await post(http, server.url() + "api/command/pause", "x", "{}")
                assert status == 403 and "read-only" in said["error"]
            history, control = control_history(recorder)
            async with WebServer(history, LOOPBACK, control=control, token="s3cret") as server:
                base = server.url().split("#")[0] + "api/command/"
                assert server.url().endswith("#token=s3cret")
                assert (await post(http, base + "pause", None, "{}"))[0] == 401
                assert (await post(http, base + "pause", "guess", "{}"))[0] == 401
                status, said = await post(http, base + "abort", "s3cret", "{}")
                assert status == 404 and "pause, resume, disable_vehicle" in said["error"]
                status, said = await post(http, base + "disable_vehicle", "s3cret", '{"sysid": 99}')
                assert status == 400 and "sysid: 99 is not in the fleet" in said["error"]
                status, said = await post(http, base + "pause", "s3cret", "[1")
                assert status == 400 and said["error"].startswith("payload: not JSON")
                status, said = await post(http, base + "pause", "s3cret", "x" * 20_000)
                assert status == 413

                async def boundary() -> None:  # what the web observer does after a step
                    while not control.pending:
                        await asyncio.sleep(0.01)
                    control.apply_pending(4)

                applier = asyncio.create_task(boundary())
                status, said = await post(http, base + "pause", "s3cret", "{}")
                await applier
                assert status == 200 and said == {"ok": True, "applied_at_step": 4}
                assert control.mission.paused
                applier = asyncio.create_task(boundary())
                status, said = await post(http, base + "pause", "s3cret", "{}")
                await applier
                assert status == 409 and said["error"] == "already paused"
                control.end()
                status, said = await post(http, base + "resume", "s3cret", "{}")
                assert status == 409 and said["error"] == "the mission has ended"

    asyncio.run(body())


def test_web_addresses_and_a_taken_port() -> None:
    assert parse_web_address("127.0.0.1:8080") == WebAddress(host="127.0.0.1", port=8080)
    assert parse_web_address("[::1]:0") == WebAddress(host="::1", port=0)
    for bad, why in (
        ("8080", "expected HOST:PORT"),
        (":8080", "expected HOST:PORT"),
        ("h:x", "not a number"),
        ("h:70000", "not in 0..65535"),
    ):
        with pytest.raises(ValueError, match=why):
            parse_web_address(bad)
    taken = bind_web(LOOPBACK)
    try:
        port = taken.getsockname()[1]
        with pytest.raises(WebOpenError, match="the port is in use"):
            bind_web(WebAddress(host="127.0.0.1", port=port))
    finally:
        taken.close()
    with pytest.raises(WebOpenError, match="not an address of this machine"):
        bind_web(WebAddress(host="192.0.2.1", port=0))


def test_a_page_stalled_in_flow_control_neither_holds_steps_nor_the_close(
    recorded: tuple[Recorder, RunResult],
) -> None:
    """Megabytes go to a page that never reads, so its sender blocks in the socket's flow
    control: the steps still go to a reading page, and closing gives up on the stalled one."""
    recorder, _ = recorded
    views = [dataclasses.replace(recorder.views[k % 40], step=k) for k in range(800)]

    async def body() -> None:
        history = empty_history(recorder)
        server = WebServer(history, LOOPBACK, min_interval_s=0.0)
        await server.start()
        assert server.bound is not None
        stalled = await asyncio.to_thread(stalled_page, server.bound.port)
        async with aiohttp.ClientSession() as http:
            reader = await http.ws_connect(f"http://127.0.0.1:{server.bound.port}/ws")
            for view in views:
                history.append(view)
                await asyncio.sleep(0)
            updates = await read_until(reader, len(views))
            assert steps_of(updates) == [k % 40 for k in range(len(views))]  # each once, in order
            await asyncio.sleep(0.2)
            behind = [v for v in server._pages.values() if v < history.version]
            assert behind, "the stalled page kept up: it was not stalled"
            t0 = time.perf_counter()
            await server.close(flush_s=0.5)
            assert time.perf_counter() - t0 < 5
            await reader.close()
        stalled.close()

    asyncio.run(body())

"""The live map of a swarm in two MAVLink networks, read over its WebSocket as a page reads it.

`gcs serve --network-size 2` flies 4 UAVs as system ids 1, 2 of network 0 and
1, 2 of network 1: the page names them by their keys (1, 2, 257, 258), its
vehicle list finds each one's link, and `gcs replay` rebuilds the run from its
two tlogs (mission.tlog, mission-net1.tlog) to the same steps. No browser: the
data the page draws from, not the drawing (tests/integration/test_web_browser.py).
"""

from __future__ import annotations

import asyncio
import csv
import json
import signal
from pathlib import Path
from typing import Any

import aiohttp
import pytest
from served import GcsProcess, ServedProcess

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(180)]

MISSION = ["--spawn", "4", "--uavs", "4", "--steps", "10", "--seed", "3", "--network-size", "2"]
KEYS = [1, 2, 257, 258]


async def read_page(url: str, until: str) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The mission message and every update up to the first whose status is `until`."""
    ws_url = url.split("#")[0].replace("http://", "ws://") + "ws"
    async with aiohttp.ClientSession() as http, http.ws_connect(ws_url) as ws:
        mission = json.loads(await asyncio.wait_for(ws.receive_str(), 30))
        updates: list[dict[str, Any]] = []
        while not updates or updates[-1]["state"]["status"] != until:
            updates.append(json.loads(await asyncio.wait_for(ws.receive_str(), 90)))
        return mission, updates


def url_of(process: GcsProcess) -> str:
    (m,) = process.wait_for(r"web page on (http://\S+)", timeout_s=60)
    return m.group(1)


def steps_of(updates: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [s for u in updates for s in u["steps"]]


def test_two_networks_live_and_replayed(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    served = ServedProcess([*MISSION, "--web", "127.0.0.1:0", "--web-linger", "60"], folder)
    try:
        mission, updates = asyncio.run(read_page(url_of(served), "finished"))
        served.wait_for("stays on the web page")  # records written
        assert mission["keys"] == KEYS
        assert mission["vehicle_names"][2] == "system id 1 of network 1"
        fleet = updates[-1]["fleet"]
        assert [row["sysid"] for row in fleet] == KEYS
        assert [row["link"] for row in fleet] == ["connected"] * 4
        live_steps = steps_of(updates)
        assert [s["step"] for s in live_steps] == list(range(11))  # every step, once
        summary = json.loads((folder / "summary.json").read_text())
        assert updates[-1]["summary"]["targets_found"] == summary["targets_found"]
        assert {p.name for p in folder.glob("*.tlog")} == {"mission.tlog", "mission-net1.tlog"}
        served.proc.send_signal(signal.SIGTERM)
        assert served.finish(timeout_s=30)[0] == 0
    finally:
        if served.running:
            served.finish(timeout_s=1)

    replay = GcsProcess(["replay", str(folder), "--web", "127.0.0.1:0"])
    try:
        mission, updates = asyncio.run(read_page(url_of(replay), "replay"))
        assert mission["keys"] == KEYS and mission["kind"] == "replay"
        replayed = steps_of(updates)
        with (folder / "curves.csv").open() as f:
            curves = list(csv.DictReader(f))
        assert [s["targets_found"] for s in replayed] == [int(c["targets_found"]) for c in curves]
        assert [s["coverage"] for s in replayed] == pytest.approx(
            [float(c["coverage"]) for c in curves], abs=1e-6
        )
        # both networks' reports were read: every UAV at the cell the live page showed
        assert [[v["cell"] for v in s["uavs"]] for s in replayed] == [
            [v["cell"] for v in s["uavs"]] for s in live_steps
        ]
        replay.proc.send_signal(signal.SIGINT)
        assert replay.finish(timeout_s=20)[0] == 0
    finally:
        if replay.running:
            replay.finish(timeout_s=1)

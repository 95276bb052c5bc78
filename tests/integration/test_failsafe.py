"""The ground station dies mid-mission: its vehicles loiter, then fly home (their telemetry).

Real `vehicles run` processes and a real `gcs serve`; the failsafe's timeouts
are set over MAVLink (PARAM_SET, read back) before the mission. The ground
station is killed with SIGKILL; a passive listener on its port (it never
sends, so the vehicles hear no ground station) then reads each vehicle's
HEARTBEAT, STATUSTEXT and GLOBAL_POSITION_INT.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from tools import free_udp_port, gcs_command

from gcs.server.checkpoint import CHECKPOINT_NAME
from gcs.server.spawn import vehicles_executable
from protocol import codec
from protocol.ardupilot import PlaneMode
from protocol.geo import e7_to_deg, scenario_geo
from protocol.link import open_link
from scenarios import load_scenario
from scenarios.schema import start_cells

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]

UAVS = 3
SHORT_S = 2.0
LONG_S = 7.0
SCENARIO = ["--scenario", "paper", "--uavs", str(UAVS), "--steps", "100000"]
TICKS_BEFORE_KILL = 10
"""Steps flown before the ground station is killed (the aircraft have left home)."""


@pytest.fixture
def vehicles(tmp_path: Path) -> Iterator[tuple[int, list[subprocess.Popen[bytes]]]]:
    port = free_udp_port()
    procs = []
    for sysid in range(1, UAVS + 1):
        log = (tmp_path / f"vehicle-{sysid}.log").open("wb")
        procs.append(
            subprocess.Popen(
                [
                    *vehicles_executable(),
                    "run",
                    "--sysid",
                    str(sysid),
                    *SCENARIO,
                    "--gcs",
                    f"udpout:127.0.0.1:{port}",
                    "--speedup",
                    "20",
                    "--takeoff-command",
                    "--log-level",
                    "warning",
                ],
                stdout=log,
                stderr=log,
                start_new_session=True,
            )
        )
        log.close()
    try:
        yield port, procs
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=10)


async def set_failsafe_timeouts(port: int) -> dict[int, dict[str, float]]:
    """PARAM_SET FS_SHORT_TIMEOUT and FS_LONG_TIMEOUT on every vehicle; the values read back."""
    m = codec.mavlink_module()
    got: dict[int, dict[str, float]] = {s: {} for s in range(1, UAVS + 1)}
    link = await open_link(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    async with link:
        async with asyncio.timeout(30):
            while any(len(v) < 2 for v in got.values()):
                for sysid in got:
                    for name, value in (("FS_SHORT_TIMEOUT", SHORT_S), ("FS_LONG_TIMEOUT", LONG_S)):
                        if name not in got[sysid] and sysid in link.peers:
                            link.send_to_system(
                                sysid,
                                m.MAVLink_param_set_message(sysid, 1, name.encode(), value, 9),
                            )
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(0.5):
                        while True:
                            r = await link.recv()
                            msg = r.message
                            if msg.get_type() == "PARAM_VALUE":
                                name = msg.param_id
                                if name.startswith("FS_"):
                                    got[msg.get_srcSystem()][name] = msg.param_value
    return got


async def listen(port: int, seconds: float) -> list[tuple[float, int, object]]:
    """(time, system id, message) of everything the vehicles send, for `seconds`; never sends."""
    out: list[tuple[float, int, object]] = []
    link = await open_link(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    t0 = time.monotonic()
    async with link:
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(seconds):
                while True:
                    r = await link.recv()
                    out.append((time.monotonic() - t0, r.message.get_srcSystem(), r.message))
    return out


def test_vehicles_loiter_then_return_home_when_the_ground_station_dies(
    vehicles: tuple[int, list[subprocess.Popen[bytes]]], tmp_path: Path
) -> None:
    port, procs = vehicles
    values = asyncio.run(set_failsafe_timeouts(port))
    assert values == {
        s: {"FS_SHORT_TIMEOUT": SHORT_S, "FS_LONG_TIMEOUT": LONG_S} for s in range(1, UAVS + 1)
    }
    err = (tmp_path / "gcs.err").open("wb")
    gcs = subprocess.Popen(
        [
            *gcs_command(),
            "serve",
            "--listen",
            f"udpin:127.0.0.1:{port}",
            *SCENARIO[2:],
            "--takeoff",
            "command",
            "--out",
            str(tmp_path / "run"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=err,
        start_new_session=True,
    )
    try:
        # set-up, then steps until the aircraft have left their start cells: ten ticks in
        # the checkpoint journal (a count of steps, not a timer: at a load of 24 on two
        # cores, 3 s after discovery the aircraft were still at home)
        journal = tmp_path / "run" / CHECKPOINT_NAME
        deadline = time.monotonic() + 60
        while not journal.exists() or journal.read_bytes().count(b"\n") < 1 + TICKS_BEFORE_KILL:
            assert time.monotonic() < deadline and gcs.poll() is None
            time.sleep(0.01)
    finally:
        os.killpg(gcs.pid, signal.SIGKILL)
        gcs.wait(timeout=10)
        err.close()
    heard = asyncio.run(listen(port, LONG_S + 10.0))
    scenario = load_scenario("paper", uavs=UAVS, steps=100000)
    geo = scenario_geo(scenario)
    homes = {u + 1: (int(c[0]), int(c[1])) for u, c in enumerate(start_cells(scenario))}
    for sysid in range(1, UAVS + 1):
        mine = [(t, msg) for t, s, msg in heard if s == sysid]
        modes = [
            (t, PlaneMode(msg.custom_mode)) for t, msg in mine if msg.get_type() == "HEARTBEAT"
        ]
        texts = [(t, msg.text) for t, msg in mine if msg.get_type() == "STATUSTEXT"]
        sequence = [m for i, (_, m) in enumerate(modes) if i == 0 or modes[i - 1][1] is not m]
        assert sequence == [PlaneMode.GUIDED, PlaneMode.CIRCLE, PlaneMode.RTL], modes
        circle_t = next(t for t, m in modes if m is PlaneMode.CIRCLE)
        rtl_t = next(t for t, m in modes if m is PlaneMode.RTL)
        assert circle_t < LONG_S - SHORT_S and rtl_t > circle_t + 3.0
        said = [text for _, text in texts]
        assert "GCS Short Failsafe: switched to CIRCLE" in said and "GCS Failsafe On: RTL" in said

        def from_home(msg: object, home: tuple[int, int] = homes[sysid]) -> int:
            found = geo.latlon_to_cell(e7_to_deg(msg.lat), e7_to_deg(msg.lon))  # type: ignore[attr-defined]
            return max(abs(found.ix - home[0]), abs(found.iy - home[1]))

        positions = [
            (t, from_home(msg)) for t, msg in mine if msg.get_type() == "GLOBAL_POSITION_INT"
        ]
        held = [d for t, d in positions if circle_t < t < rtl_t]
        after = [d for t, d in positions if t > rtl_t + 0.5]
        assert held and len(set(held)) == 1  # loitering in its cell, the mission held
        assert after and after[-1] < held[0]  # on its way home (after turning round)
    assert all(p.poll() is None for p in procs)

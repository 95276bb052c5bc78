"""`gcs.server.takeoff`: ArduPlane's take-off against real simulated vehicles, and its refusals.

The simulated vehicles (`vehicles spawn`, without --takeoff-command) answer as
ArduPlane without QuadPlane: NAV_TAKEOFF FAILED, a take-off in mode TAKEOFF
once armed, TKOFF_ALT readable. `--takeoff mode` flies them; `--takeoff
command` is refused with a clear error that says what to use instead. The
fakes answer no parameter, so the mode take-off stops naming TKOFF_ALT.
"""

from __future__ import annotations

import asyncio
import json
import socket
import subprocess
import sys

import pytest
import serve_fakes

from gcs.server.config import Takeoff
from gcs.server.errors import VehicleRefusedError
from scenarios import load_scenario

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]

SCENARIO = ["--scenario", "paper", "--uavs", "2", "--steps", "4"]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def serve_spawned(takeoff: str) -> subprocess.CompletedProcess[str]:
    """`gcs serve --takeoff TAKEOFF` with two ArduPlane-like vehicles (speed-up 50)."""
    port = free_udp_port()
    vehicles = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "vehicles",
            "spawn",
            "-n",
            "2",
            "--speedup",
            "50",
            "--gcs",
            f"udpout:127.0.0.1:{port}",
            "--log-level",
            "warning",
            *SCENARIO,
        ],
        stdin=subprocess.DEVNULL,
    )
    try:
        return subprocess.run(
            [
                sys.executable,
                "-m",
                "gcs",
                "serve",
                *SCENARIO,
                "--takeoff",
                takeoff,
                "--listen",
                f"udpin:127.0.0.1:{port}",
                "--json",
                "--discovery-timeout",
                "30",
            ],
            capture_output=True,
            text=True,
            timeout=90,
            check=False,
        )
    finally:
        vehicles.terminate()
        vehicles.wait(timeout=15)


def test_the_mode_take_off_climbs_to_tkoff_alt_then_flies_the_lockstep_mission() -> None:
    done = serve_spawned("mode")
    assert done.returncode == 0, done.stderr
    for sysid in (1, 2):
        assert f"system id {sysid}: mode TAKEOFF to TKOFF_ALT 120 m" in done.stderr
        assert f"system id {sysid}: take-off done, GUIDED" in done.stderr
    simulated = subprocess.run(
        [sys.executable, "-m", "gcs", "simulate", *SCENARIO, "--json"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    assert done.stdout == simulated.stdout
    assert json.loads(done.stdout)["curves"]["alive"] == [2] * 5


def test_a_take_off_by_command_is_refused_by_a_plane_and_the_error_says_what_to_do() -> None:
    done = serve_spawned("command")
    assert done.returncode == 1
    assert "answered MAV_CMD_NAV_TAKEOFF with FAILED" in done.stderr
    assert "use --takeoff mode" in done.stderr
    assert "Traceback" not in done.stderr


def test_an_autopilot_without_tkoff_alt_stops_the_mode_take_off_naming_it() -> None:
    s = load_scenario("paper", uavs=2, steps=3)

    async def go() -> object:
        return await asyncio.wait_for(serve_fakes.fly(s, "iapf", 0, takeoff=Takeoff.MODE), 60)

    with pytest.raises(VehicleRefusedError, match="did not answer PARAM_REQUEST_READ TKOFF_ALT"):
        asyncio.run(go())

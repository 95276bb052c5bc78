"""`gcs.server.takeoff`: ArduPlane's take-off against real simulated vehicles, and its refusals.

The simulated vehicles (`vehicles spawn`, without --takeoff-command) answer as
ArduPlane without QuadPlane: NAV_TAKEOFF FAILED, a take-off in mode TAKEOFF
once armed, TKOFF_ALT readable. `--takeoff mode` flies them; `--takeoff
command` is refused with a clear error that says what to use instead. The
fakes answer no parameter, so each leaves the mission naming TKOFF_ALT (and
with none left the mission is aborted); an autopilot whose arming never passes
leaves at the deadline, named with its last refusal.
"""

from __future__ import annotations

import asyncio
import json
import socket
import subprocess
import sys

import pytest
import serve_fakes

from gcs.server.config import ServeConfig, Takeoff
from gcs.server.errors import NoVehicleLeftError
from gcs.server.serve import serve
from protocol import ardupilot, codec
from protocol.link import open_link
from protocol.states import Planner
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


def test_autopilots_without_tkoff_alt_leave_the_mode_take_off_naming_it() -> None:
    s = load_scenario("paper", uavs=2, steps=3)

    async def go() -> object:
        return await asyncio.wait_for(serve_fakes.fly(s, Planner.IAPF, 0, takeoff=Takeoff.MODE), 60)

    with pytest.raises(NoVehicleLeftError) as caught:
        asyncio.run(go())
    text = str(caught.value)
    assert text.startswith("no vehicle is left after the take-off")
    for sysid in (1, 2):
        assert f"system id {sysid}: lost (no answer to PARAM_REQUEST_READ TKOFF_ALT" in text


async def refusing_autopilot(port: int, stop: asyncio.Event) -> None:
    """An ArduPlane whose pre-arm checks never pass: TKOFF_ALT 50, modes ACCEPTED, arming FAILED."""
    m = codec.mavlink_module()
    link = await open_link(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
    try:
        while not stop.is_set():
            link.send(ardupilot.vehicle_heartbeat(ardupilot.PlaneMode.MANUAL, armed=False))
            try:
                got = await link.recv_match(lambda r: True, timeout_s=0.2)
            except TimeoutError:
                continue
            msg = got.message
            if msg.get_type() == "HLAPF_MISSION_START":  # any "HLAPF:" text answers it
                link.send(m.MAVLink_statustext_message(6, b"HLAPF: mission accepted"))
            elif msg.get_type() == "PARAM_REQUEST_READ":
                link.send(m.MAVLink_param_value_message(b"TKOFF_ALT", 50.0, 9, 1, 0))
            elif msg.get_type() == "COMMAND_LONG":
                refused = msg.command == m.MAV_CMD_COMPONENT_ARM_DISARM
                result = m.MAV_RESULT_FAILED if refused else m.MAV_RESULT_ACCEPTED
                link.send(m.MAVLink_command_ack_message(msg.command, result, 0, 0, 255, 190))
    finally:
        link.close()


def test_arming_that_never_passes_takes_the_vehicle_out_naming_the_refusal() -> None:
    s = load_scenario("paper", uavs=1, steps=2)
    port = free_udp_port()

    async def go() -> None:
        stop = asyncio.Event()
        autopilot = asyncio.create_task(refusing_autopilot(port, stop))
        config = ServeConfig(
            listen=f"udpin:127.0.0.1:{port}", takeoff_timeout_s=3.0, setup_timeout_s=10.0
        )
        try:
            await serve(s, Planner.IAPF, 0, config)
        finally:
            stop.set()
            await autopilot

    with pytest.raises(NoVehicleLeftError) as caught:
        asyncio.run(asyncio.wait_for(go(), 30))
    text = str(caught.value)
    assert "system id 1: lost (take-off not done within 3 s" in text
    assert "arming refused" in text and "last FAILED" in text

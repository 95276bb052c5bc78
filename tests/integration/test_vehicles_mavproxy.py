"""A real third-party peer: MAVProxy (from PyPI, headless) between the vehicles and a client.

1. MAVProxy flies a vehicle with its own commands, one master per vehicle:

       vehicles spawn -n 2 --gcs udpin:127.0.0.1:P        (vehicles listen on P, P+1)
       mavproxy.py --master=udpout:127.0.0.1:P --master=udpout:127.0.0.1:P+1
                   --out=udpout:127.0.0.1:Q --non-interactive --logfile=mav.tlog
                   --cmd="mode takeoff; arm throttle; mode guided; guided LAT LON 150"

   MAVProxy runs --cmd at once, so its masters must be able to send before they
   have heard anything: udpout masters. A client on Q flies the other vehicle
   through MAVProxy's forwarding; MAVProxy's .tlog is then read with
   pymavlink's mavutil (in a child interpreter, so that its MAVLINK20 switch does
   not leak into other tests). With several master links MAVProxy sends a
   message without a target (our private ones) to its current link only.
2. The swarm set-up, one udpin master that all vehicles send to: MAVProxy writes
   every packet to every vehicle (pymavlink's udpin server), so commands reach
   the vehicle they address and a target-less private message reaches all.
"""

from __future__ import annotations

import asyncio
import json
import math
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from tools import find_tool, skip_without

from protocol import ardupilot, codec, encoding
from protocol.command import CommandInt, CommandLong
from protocol.geo import scenario_geo
from protocol.link import MavlinkLink, Received, open_link
from protocol.messages import MissionStart, Planner
from scenarios import load_scenario

pytestmark = [pytest.mark.integration, pytest.mark.timeout(90)]

MAVPROXY = find_tool("mavproxy.py")
GEO = scenario_geo(load_scenario("paper"))
MAVPROXY_TARGET = (12, 30)
"""Where MAVProxy's own `guided` sends vehicle 1."""
CLIENT_TARGET = (55, 20)
"""Where the client sends vehicle 2 through MAVProxy."""

READ_TLOG = """
import json, os, sys
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
log = mavutil.mavlink_connection(sys.argv[1])
seen = {}
reposition = []
while True:
    m = log.recv_match()
    if m is None:
        break
    seen.setdefault(m.get_type(), set()).add(m.get_srcSystem())
    if m.get_type() == "COMMAND_INT" and m.command == 192:
        reposition.append([m.target_system, m.x, m.y])
print(json.dumps({"seen": {k: sorted(v) for k, v in seen.items()}, "reposition": reposition}))
"""


def free_ports(n: int) -> int:
    """A base port with n consecutive free UDP ports."""
    for _ in range(50):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            base = int(s.getsockname()[1])
        if base + n > 65535:
            continue
        try:
            socks = []
            for port in range(base, base + n):
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(sock)
                sock.bind(("127.0.0.1", port))
        except OSError:
            continue
        finally:
            for sock in socks:
                sock.close()
        return base
    raise RuntimeError("no consecutive free UDP ports")


def of(kind: str, sysid: int) -> Callable[[Received], bool]:
    return lambda r: r.message.get_type() == kind and r.message.get_srcSystem() == sysid


async def command(link: MavlinkLink, request: CommandLong | CommandInt) -> int:
    for attempt in range(5):
        link.send(request.to_message(attempt))  # to MAVProxy, which routes it by target_system
        try:
            got = await link.recv_match(
                lambda r: (
                    of("COMMAND_ACK", request.target_system)(r)
                    and r.message.command == request.command
                ),
                timeout_s=1.5,
            )
        except TimeoutError:
            continue
        return int(got.message.result)
    raise AssertionError(f"no COMMAND_ACK for {request.command} through MAVProxy")


async def approach(link: MavlinkLink, sysid: int, cell: tuple[int, int]) -> list[float]:
    """Distances (km) of `sysid` to `cell` from its GLOBAL_POSITION_INT until within 1.5 km."""
    goal = GEO.cell_to_km(*cell)
    distances: list[float] = []
    async with asyncio.timeout(30):
        while not distances or distances[-1] > 1.5:
            got = await link.recv_match(of("GLOBAL_POSITION_INT", sysid), timeout_s=10)
            x, y = GEO.latlon_to_km(got.message.lat / 1e7, got.message.lon / 1e7)
            distances.append(math.hypot(x - goal[0], y - goal[1]))
    return distances


@pytest.mark.skipif(
    skip_without(MAVPROXY, "mavproxy.py"), reason="mavproxy.py (pip install MAVProxy) not installed"
)
def test_mavproxy_sees_the_vehicles_flies_them_and_logs_them(tmp_path: Path) -> None:
    assert MAVPROXY is not None
    vehicle_port = free_ports(2)
    client_port = free_ports(1)
    vehicles = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "vehicles",
            "spawn",
            "-n",
            "2",
            "--per-process",
            "1",  # two autopilots, a port each: MAVProxy's two masters
            "--gcs",
            f"udpin:127.0.0.1:{vehicle_port}",
            "--speedup",
            "100",
            "--tlog-dir",
            str(tmp_path / "vehicles"),
            "--log-level",
            "warning",
        ]
    )
    # MAVProxy runs --cmd at once: the vehicles must listen first (a link opens its tlog
    # right after binding its socket)
    deadline = time.monotonic() + 30
    while not all((tmp_path / "vehicles" / f"vehicle-{i}.tlog").exists() for i in (1, 2)):
        assert time.monotonic() < deadline and vehicles.poll() is None, "vehicles did not start"
        time.sleep(0.05)
    lat, lon = GEO.cell_to_latlon(*MAVPROXY_TARGET)
    mavproxy_log = tmp_path / "mavproxy.out"
    tlog = tmp_path / "mav.tlog"

    async def main() -> dict[str, Any]:
        client = await open_link(
            f"udpin:127.0.0.1:{client_port}", source_system=255, source_component=190
        )
        with mavproxy_log.open("wb") as out:
            mavproxy = subprocess.Popen(
                [
                    MAVPROXY,
                    f"--master=udpout:127.0.0.1:{vehicle_port}",
                    f"--master=udpout:127.0.0.1:{vehicle_port + 1}",
                    f"--out=udpout:127.0.0.1:{client_port}",
                    "--non-interactive",
                    f"--state-basedir={tmp_path}",
                    f"--logfile={tlog}",
                    "--default-modules=link,mode,cmdlong,param,wp,arm,log",
                    # ArduPlane's take-off: armed in TAKEOFF it climbs (NAV_TAKEOFF: FAILED)
                    "--cmd=mode takeoff; arm throttle; mode guided; "
                    f"guided {lat:.7f} {lon:.7f} 150",
                ],
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                cwd=tmp_path,
            )
            try:
                async with client:
                    return await through_mavproxy(client)
            finally:
                mavproxy.send_signal(signal.SIGINT)
                try:
                    mavproxy.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    mavproxy.kill()
                    mavproxy.wait()

    try:
        seen = asyncio.run(main())
    finally:
        vehicles.send_signal(signal.SIGINT)
        assert vehicles.wait(timeout=15) == 0
    output = mavproxy_log.read_text(errors="replace")
    assert "Detected vehicle 1:1" in output and "Detected vehicle 2:1" in output, output
    assert "DO_REPOSITION: ACCEPTED" in output, output  # MAVProxy's own `guided`
    assert seen["mavproxy_flew_vehicle_1"][-1] <= 1.5
    assert seen["client_flew_vehicle_2"][-1] <= 1.5
    # A private (target-less) message crossed MAVProxy both ways, to its current link.
    assert seen["refusals"] == [1]

    parsed = subprocess.run(
        [sys.executable, "-c", READ_TLOG, str(tlog)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    log = json.loads(parsed.stdout)
    assert set(log["seen"]["HEARTBEAT"]) >= {1, 2}
    assert set(log["seen"]["GLOBAL_POSITION_INT"]) >= {1, 2}
    assert set(log["seen"]["COMMAND_ACK"]) >= {1, 2}
    targets = {tuple(r) for r in log["reposition"]}
    assert (2, *GEO.cell_to_e7(*CLIENT_TARGET)) in targets  # the client's, via MAVProxy


def heartbeat(received: Received) -> bool:
    return bool(received.message.get_type() == "HEARTBEAT")


async def through_mavproxy(client: MavlinkLink) -> dict[str, Any]:
    """Everything the client does and sees on MAVProxy's output."""
    seen: set[int] = set()
    async with asyncio.timeout(40):
        while seen != {1, 2}:
            got = await client.recv_match(heartbeat, timeout_s=40)
            seen.add(got.message.get_srcSystem())
    result: dict[str, Any] = {"mavproxy_flew_vehicle_1": await approach(client, 1, MAVPROXY_TARGET)}
    m = codec.mavlink_module()
    assert await command(client, ardupilot.set_mode(2, ardupilot.PlaneMode.TAKEOFF)) == 0
    assert await command(client, ardupilot.arm(2)) == 0
    assert await command(client, ardupilot.set_mode(2, ardupilot.PlaneMode.GUIDED)) == 0
    interval = CommandLong(
        target_system=2, target_component=1, command=511, param1=33, param2=50_000
    )
    assert await command(client, interval) == 0
    lat_e7, lon_e7 = GEO.cell_to_e7(*CLIENT_TARGET)
    go = ardupilot.do_reposition(2, lat_e7=lat_e7, lon_e7=lon_e7, alt_m=120.0)
    assert await command(client, go) == m.MAV_RESULT_ACCEPTED
    result["client_flew_vehicle_2"] = await approach(client, 2, CLIENT_TARGET)
    result["refusals"] = sorted(await refusals(client, {1}))
    return result


async def refusals(client: MavlinkLink, expected: set[int]) -> set[int]:
    """Who refuses a MISSION_START of another scenario (sent until `expected` have, then 1 s)."""
    start = MissionStart(
        mission_id=99,
        seed=0,
        steps=1,
        planner=Planner.HL_APF,
        scenario_hash=bytes(32),
        uav_count=2,
        first_sysid=1,
    )
    refused: set[int] = set()
    async with asyncio.timeout(20):
        while not expected <= refused:
            client.send(encoding.to_mavlink(start))
            try:
                got = await client.recv_match(mismatch, timeout_s=1.0)
            except TimeoutError:
                continue
            refused.add(got.message.get_srcSystem())
        client.send(encoding.to_mavlink(start))
        while True:  # does anyone else answer?
            try:
                got = await client.recv_match(mismatch, timeout_s=1.0)
            except TimeoutError:
                break
            refused.add(got.message.get_srcSystem())
    return refused


def mismatch(received: Received) -> bool:
    msg = received.message
    return bool(
        msg.get_type() == "STATUSTEXT" and str(msg.text).startswith("HLAPF: scenario mismatch")
    )


@pytest.mark.skipif(
    skip_without(MAVPROXY, "mavproxy.py"), reason="mavproxy.py (pip install MAVProxy) not installed"
)
def test_one_mavproxy_udpin_master_reaches_every_vehicle(tmp_path: Path) -> None:
    assert MAVPROXY is not None
    master_port = free_ports(1)
    client_port = free_ports(1)
    vehicles = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "vehicles",
            "spawn",
            "-n",
            "2",
            "--gcs",
            f"udpout:127.0.0.1:{master_port}",
            "--log-level",
            "warning",
        ]
    )

    async def main() -> tuple[int, list[int]]:
        client = await open_link(
            f"udpin:127.0.0.1:{client_port}", source_system=255, source_component=190
        )
        mavproxy = subprocess.Popen(
            [
                MAVPROXY,
                f"--master=udpin:127.0.0.1:{master_port}",
                f"--out=udpout:127.0.0.1:{client_port}",
                "--non-interactive",
                f"--state-basedir={tmp_path}",
                f"--logfile={tmp_path / 'mav.tlog'}",
                "--default-modules=link,mode,cmdlong,param,log",
            ],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            cwd=tmp_path,
        )
        try:
            async with client:
                seen: set[int] = set()
                async with asyncio.timeout(40):
                    while seen != {1, 2}:
                        got = await client.recv_match(heartbeat, timeout_s=40)
                        seen.add(got.message.get_srcSystem())
                mode = await command(client, ardupilot.set_mode(2, ardupilot.PlaneMode.LOITER))
                return mode, sorted(await refusals(client, {1, 2}))
        finally:
            mavproxy.send_signal(signal.SIGINT)
            try:
                mavproxy.wait(timeout=10)
            except subprocess.TimeoutExpired:
                mavproxy.kill()
                mavproxy.wait()

    try:
        mode, refused = asyncio.run(main())
    finally:
        vehicles.send_signal(signal.SIGINT)
        assert vehicles.wait(timeout=15) == 0
    assert mode == 0  # the ACK came from vehicle 2 (`command` checks who sent it)
    assert refused == [1, 2]

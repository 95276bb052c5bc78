"""`vehicles spawn` over real loopback UDP, seen by a ground-station test client.

The client is the generated pymavlink codec on `protocol.link` (system 255,
component 190), as a ground station would be; the vehicles are real child
processes. Everything stays on 127.0.0.1 and every wait is bounded.
"""

from __future__ import annotations

import asyncio
import math
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Awaitable, Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import pytest
from tools import pid_with_udp_port

from protocol import ardupilot, codec, encoding
from protocol.command import CommandInt, CommandLong
from protocol.geo import scenario_geo
from protocol.link import MavlinkLink, Received, open_link
from protocol.messages import MissionStart, Planner
from protocol.mission import (
    DownloadDone,
    MissionDownloader,
    MissionUploader,
    UploadDone,
    waypoint,
    with_home,
)
from protocol.mission_items import home_item
from protocol.runner import drive
from protocol.tlog import read_tlog
from scenarios import load_scenario
from scenarios.schema import start_cells

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]

N = 3
SPEEDUP = 200.0
T = TypeVar("T")


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def spawn(*args: str, stderr: Any = None) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "vehicles", "spawn", "--log-level", "warning", *args],
        stderr=stderr,
    )


def children_of(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    if not path.exists():
        pytest.skip("needs Linux /proc to find the child processes")
    return [int(p) for p in path.read_text().split()]


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").exists() and " Z " not in Path(f"/proc/{pid}/stat").read_text()


def stop(proc: subprocess.Popen[bytes], signum: int = signal.SIGINT) -> int:
    if proc.poll() is None:
        proc.send_signal(signum)
    try:
        return proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise


class Swarm:
    """Spawned vehicles sending to a fixed port on which each test opens its own link."""

    def __init__(self, tmp: Path) -> None:
        self.port = free_udp_port()
        self.tlog_dir = tmp / "tlogs"
        self.proc = spawn(
            "-n",
            str(N),
            "--per-process",
            "1",  # a process each, as autopilots are
            "--gcs",
            f"udpout:127.0.0.1:{self.port}",
            "--speedup",
            str(SPEEDUP),
            "--tlog-dir",
            str(self.tlog_dir),
        )
        self.scenario = load_scenario("paper")
        self.geo = scenario_geo(self.scenario)

    def run(self, body: Callable[[MavlinkLink], Awaitable[T]]) -> T:
        async def main() -> T:
            link = await open_link(
                f"udpin:127.0.0.1:{self.port}", source_system=255, source_component=190
            )
            async with link:
                await heartbeats(link, set(range(1, N + 1)), timeout_s=30)
                return await body(link)

        return asyncio.run(main())


@pytest.fixture(scope="module")
def swarm(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Swarm]:
    s = Swarm(tmp_path_factory.mktemp("swarm"))
    yield s
    assert stop(s.proc) == 0


async def heartbeats(link: MavlinkLink, sysids: set[int], *, timeout_s: float) -> dict[int, Any]:
    seen: dict[int, Any] = {}
    async with asyncio.timeout(timeout_s):
        while set(seen) != sysids:
            got = await link.recv()
            if got.message.get_type() == "HEARTBEAT":
                seen[got.message.get_srcSystem()] = got.message
    return seen


def heard_at(port: int, sysids: set[int]) -> dict[int, Any]:
    """The first HEARTBEAT of each of `sysids` at a link of ours on `port`."""

    async def main() -> dict[int, Any]:
        link = await open_link(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        async with link:
            return await heartbeats(link, sysids, timeout_s=30)

    return asyncio.run(main())


def of(kind: str, sysid: int) -> Callable[[Received], bool]:
    return lambda r: r.message.get_type() == kind and r.message.get_srcSystem() == sysid


async def command(link: MavlinkLink, request: CommandLong | CommandInt) -> int:
    """Send with retries until the COMMAND_ACK comes; its result."""
    sysid = request.target_system
    for attempt in range(5):
        link.send_to_system(sysid, request.to_message(attempt))
        try:
            got = await link.recv_match(
                lambda r: of("COMMAND_ACK", sysid)(r) and r.message.command == request.command,
                timeout_s=1.0,
            )
        except TimeoutError:
            continue
        return int(got.message.result)
    raise AssertionError(f"no COMMAND_ACK for command {request.command} from {sysid}")


def test_every_vehicle_heartbeats_as_an_ardupilot_plane(swarm: Swarm) -> None:
    async def body(link: MavlinkLink) -> None:
        seen = await heartbeats(link, set(range(1, N + 1)), timeout_s=5)
        m = codec.mavlink_module()
        for sysid, hb in seen.items():
            assert (hb.type, hb.autopilot) == (m.MAV_TYPE_FIXED_WING, m.MAV_AUTOPILOT_ARDUPILOTMEGA)
            assert hb.base_mode & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, sysid
        assert sorted(link.peers) == list(range(1, N + 1))
        assert len(set(link.peers.values())) == N  # each its own socket

    swarm.run(body)


def test_mode_arm_takeoff_reposition_and_it_flies_there(swarm: Swarm) -> None:
    sysid = 2
    target = (20, 25)

    async def body(link: MavlinkLink) -> float:
        m = codec.mavlink_module()
        assert await command(link, ardupilot.set_mode(sysid, ardupilot.PlaneMode.GUIDED)) == 0
        hb = await link.recv_match(of("HEARTBEAT", sysid), timeout_s=3)
        while hb.message.custom_mode != ardupilot.PlaneMode.GUIDED:
            hb = await link.recv_match(of("HEARTBEAT", sysid), timeout_s=3)
        assert await command(link, ardupilot.takeoff(sysid, 100.0)) == m.MAV_RESULT_FAILED
        assert await command(link, ardupilot.arm(sysid)) == m.MAV_RESULT_ACCEPTED
        assert await command(link, ardupilot.arm(sysid)) == m.MAV_RESULT_ACCEPTED
        # no QuadPlane: NAV_TAKEOFF stays FAILED; ArduPlane takes off in mode TAKEOFF
        assert await command(link, ardupilot.takeoff(sysid, 100.0)) == m.MAV_RESULT_FAILED
        takeoff = ardupilot.set_mode(sysid, ardupilot.PlaneMode.TAKEOFF)
        assert await command(link, takeoff) == m.MAV_RESULT_ACCEPTED
        guided = ardupilot.set_mode(sysid, ardupilot.PlaneMode.GUIDED)
        assert await command(link, guided) == m.MAV_RESULT_ACCEPTED
        interval = CommandLong(
            target_system=sysid,
            target_component=1,
            command=m.MAV_CMD_SET_MESSAGE_INTERVAL,
            param1=33,
            param2=50_000,
        )
        assert await command(link, interval) == m.MAV_RESULT_ACCEPTED
        lat, lon = swarm.geo.cell_to_e7(*target)
        go = ardupilot.do_reposition(sysid, lat_e7=lat, lon_e7=lon, alt_m=120.0)
        assert await command(link, go) == m.MAV_RESULT_ACCEPTED
        goal_km = swarm.geo.cell_to_km(*target)
        distances = []
        async with asyncio.timeout(20):
            while not distances or distances[-1] > 1.5:
                got = await link.recv_match(of("GLOBAL_POSITION_INT", sysid), timeout_s=5)
                x, y = swarm.geo.latlon_to_km(got.message.lat / 1e7, got.message.lon / 1e7)
                distances.append(math.hypot(x - goal_km[0], y - goal_km[1]))
        assert distances[0] > 20.0 and len(distances) > 10
        assert got.message.relative_alt > 0
        return distances[-1]

    assert swarm.run(body) <= 1.5


def test_mission_upload_and_download(swarm: Swarm) -> None:
    sysid = 3
    cells = [(30, 30), (40, 35), (45, 10)]
    plan = with_home(
        home_item(lat_e7=0, lon_e7=0, alt_m=0.0),
        [
            waypoint(seq=i + 1, lat_e7=lat, lon_e7=lon, alt_m=100.0)
            for i, (lat, lon) in enumerate(swarm.geo.cell_to_e7(*c) for c in cells)
        ],
    )

    async def body(link: MavlinkLink) -> tuple[Any, Any]:
        up = MissionUploader(target_system=sysid, items=plan, source_system=255)
        (up_done,) = await drive(link, up, done=lambda: up.done, initial=up.start(time.monotonic()))
        down = MissionDownloader(target_system=sysid, source_system=255)
        (down_done,) = await drive(
            link, down, done=lambda: down.done, initial=down.start(time.monotonic())
        )
        return up_done, down_done

    uploaded, downloaded = swarm.run(body)
    assert isinstance(uploaded, UploadDone) and uploaded.result == 0
    assert isinstance(downloaded, DownloadDone)
    assert downloaded.items[1:] == plan[1:]
    start = swarm.geo.cell_to_e7(*start_cells(swarm.scenario)[sysid - 1])
    assert (downloaded.items[0].x, downloaded.items[0].y) == start  # its own home, not ours


def test_unknown_commands_get_unsupported_not_silence(swarm: Swarm) -> None:
    async def body(link: MavlinkLink) -> list[int]:
        m = codec.mavlink_module()
        return [
            await command(
                link, CommandLong(target_system=1, target_component=1, command=m.MAV_CMD_USER_2)
            ),
            await command(
                link, CommandInt(target_system=1, target_component=1, command=31013, frame=6)
            ),
        ]

    m = codec.mavlink_module()
    assert swarm.run(body) == [m.MAV_RESULT_UNSUPPORTED] * 2


def test_params_list_read_and_set(swarm: Swarm) -> None:
    async def body(link: MavlinkLink) -> tuple[dict[str, float], Any, Any]:
        m = codec.mavlink_module()
        link.send_to_system(1, m.MAVLink_param_request_list_message(1, 1))
        values: dict[str, float] = {}
        count = None
        async with asyncio.timeout(5):
            while count is None or len(values) < count:
                got = await link.recv_match(of("PARAM_VALUE", 1), timeout_s=5)
                values[got.message.param_id] = got.message.param_value
                count = got.message.param_count
        link.send_to_system(1, m.MAVLink_param_request_read_message(1, 1, b"SYSID_THISMAV", -1))
        read = await link.recv_match(of("PARAM_VALUE", 1), timeout_s=3)
        link.send_to_system(1, m.MAVLink_param_set_message(1, 1, b"WP_RADIUS", 200.0, 4))
        written = await link.recv_match(of("PARAM_VALUE", 1), timeout_s=3)
        return values, read.message, written.message

    values, read, written = swarm.run(body)
    assert values["SYSID_THISMAV"] == 1 and "SR0_POSITION" in values
    assert (read.param_id, read.param_value) == ("SYSID_THISMAV", 1.0)
    assert (written.param_id, written.param_value) == ("WP_RADIUS", 200.0)


def statustext(received: Received) -> bool:
    return bool(received.message.get_type() == "STATUSTEXT")


def test_a_mission_of_another_scenario_is_refused_loudly(swarm: Swarm) -> None:
    async def body(link: MavlinkLink) -> dict[int, str]:
        start = MissionStart(
            mission_id=1234,
            seed=0,
            steps=swarm.scenario.steps,
            planner=Planner.HL_APF,
            scenario_hash=bytes(32),
            uav_count=swarm.scenario.uavs.count,
            first_sysid=1,
        )
        link.broadcast(encoding.to_mavlink(start))
        texts: dict[int, str] = {}
        async with asyncio.timeout(5):
            while len(texts) < N:
                got = await link.recv_match(statustext, timeout_s=5)
                if got.message.text.startswith("HLAPF"):
                    texts[got.message.get_srcSystem()] = got.message.text
        return texts

    texts = swarm.run(body)
    assert sorted(texts) == list(range(1, N + 1))
    assert all(t.startswith("HLAPF: scenario mismatch") for t in texts.values())


def test_each_vehicle_writes_a_tlog(swarm: Swarm) -> None:
    swarm.run(lambda link: heartbeats(link, {1, 2, 3}, timeout_s=5))
    for sysid in range(1, N + 1):
        path = swarm.tlog_dir / f"vehicle-{sysid}.tlog"
        mav = codec.make_mavlink(0, 0)
        kinds = {
            m.get_type()
            for record in read_tlog(path)
            for m in (mav.parse_buffer(bytes(record.packet)) or [])
            if m.get_srcSystem() == sysid
        }
        assert {"HEARTBEAT", "GLOBAL_POSITION_INT", "SYS_STATUS"} <= kinds


def test_per_process_groups_and_sigterm_stops_every_child(tmp_path: Path) -> None:
    port = free_udp_port()
    proc = spawn("-n", "4", "--per-process", "2", "--gcs", f"udpout:127.0.0.1:{port}")
    try:
        assert sorted(heard_at(port, {1, 2, 3, 4})) == [1, 2, 3, 4]
        kids = children_of(proc.pid)
        assert len(kids) == 2
        # no OpenBLAS thread pool in a vehicle (vehicles.entry), unless the user chose one:
        # one thread each, executed or forked (whose /proc environ is its parent's)
        if os.environ.get("OPENBLAS_NUM_THREADS", "1") == "1":
            for kid in kids:
                assert len(list(Path(f"/proc/{kid}/task").iterdir())) == 1, kid
    finally:
        code = stop(proc, signal.SIGTERM)
    assert code == 0
    deadline = time.monotonic() + 5
    while any(alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(k) for k in kids)


def test_cpus_puts_every_vehicle_process_on_the_cpus_given() -> None:
    if not hasattr(os, "sched_getaffinity"):
        pytest.skip("needs Linux's sched_setaffinity")
    cpu = max(os.sched_getaffinity(0))
    port = free_udp_port()
    proc = spawn(
        *("-n", "4", "--per-process", "2", "--cpus", str(cpu)),
        *("--gcs", f"udpout:127.0.0.1:{port}"),
        stderr=subprocess.PIPE,
    )
    try:
        assert sorted(heard_at(port, {1, 2, 3, 4})) == [1, 2, 3, 4]
        kids = children_of(proc.pid)
        assert len(kids) == 2
        for pid in [proc.pid, *kids]:  # as the kernel holds them, not as we asked
            status = Path(f"/proc/{pid}/status").read_text()
            assert f"Cpus_allowed_list:\t{cpu}\n" in status, (pid, status)
    finally:
        code = stop(proc, signal.SIGTERM)
    assert code == 0
    assert proc.stderr is not None
    assert (
        f"vehicles spawn: on CPU {cpu}, with its vehicle processes" in proc.stderr.read().decode()
    )


def test_a_child_that_dies_is_reported_with_its_status(tmp_path: Path) -> None:
    port = free_udp_port()
    log = tmp_path / "spawn.err"
    with log.open("wb") as err:
        proc = spawn(
            "-n", "2", "--per-process", "1", "--gcs", f"udpout:127.0.0.1:{port}", stderr=err
        )

        async def main() -> None:
            link = await open_link(
                f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
            )
            async with link:
                await heartbeats(link, {1, 2}, timeout_s=30)
                victim = pid_with_udp_port(link.peers[1][1], children_of(proc.pid))
                os.kill(victim, signal.SIGKILL)
                deadline = time.monotonic() + 10
                while "killed by SIGKILL" not in log.read_text():
                    assert time.monotonic() < deadline, log.read_text()
                    await asyncio.sleep(0.05)
                await heartbeats(link, {2}, timeout_s=5)  # the other one flies on

        try:
            asyncio.run(main())
        finally:
            code = stop(proc)
    text = log.read_text()
    assert "vehicle process for system ids 1 (pid" in text and "killed by SIGKILL" in text
    assert "Traceback" not in text
    assert code == 1  # a child died on its own

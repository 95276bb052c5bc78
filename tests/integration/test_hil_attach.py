"""`vehicles attach` over real loopback UDP: one link behind a router, and a refusal to start.

1. No ``--gcs``: a router (here a test socket standing in for mavlink-router)
   delivers the autopilot's and the ground station's traffic on one link. With
   ``--sysid`` the companion speaks first, so a router's UDP server learns of
   it; it tells the two apart by system id and answers on the same link.
2. An autopilot the companion cannot fly (PX4) stops it: exit code 1, the
   reason on stderr and as a STATUSTEXT.
"""

from __future__ import annotations

import asyncio
import subprocess
import sys
from typing import Any

import pytest

from protocol import codec, encoding
from protocol.connection import parse_connection
from protocol.geo import scenario_geo
from protocol.link import MavlinkLink, Received, open_link
from protocol.messages import MissionStart, Planner
from protocol.signing import SigningKey
from scenarios import load_scenario, scenario_hash
from scenarios.schema import start_cells
from vehicles.companion.config import CompanionConfig
from vehicles.companion.runner import CompanionLaunch, run_companion

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]

M = codec.mavlink_module()
SCENARIO = load_scenario("paper", uavs=2, steps=5)
GEO = scenario_geo(SCENARIO)


def packed(msg: Any, sender: tuple[int, int]) -> bytes:
    return bytes(codec.pack(codec.make_mavlink(*sender), msg))


def autopilot_heartbeat(autopilot: int = 3) -> Any:
    return M.MAVLink_heartbeat_message(1, autopilot, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, 3, 3)


def position(lat_e7: int, lon_e7: int) -> Any:
    return M.MAVLink_global_position_int_message(0, lat_e7, lon_e7, 584_000, 0, 0, 0, 0, 65535)


def fixed() -> list[Any]:
    """GPS_RAW_INT with a 3-D fix and SYS_STATUS with a healthy EKF: the position counts."""
    ahrs = M.MAV_SYS_STATUS_AHRS
    return [
        M.MAVLink_gps_raw_int_message(0, 3, 0, 0, 0, 100, 100, 0, 0, 10),
        M.MAVLink_sys_status_message(ahrs, ahrs, ahrs, 0, 12600, -1, 100, 0, 0, 0, 0, 0, 0),
    ]


def answers(msg: Any) -> list[Any]:
    """What an ArduPilot answers the companion's start-up requests."""
    if msg.get_type() == "PARAM_REQUEST_READ":
        return [M.MAVLink_param_value_message(b"FENCE_ENABLE", 1.0, 2, 1, 0)]
    if msg.get_type() != "COMMAND_LONG":
        return []
    ack = M.MAVLink_command_ack_message(
        msg.command, 0, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
    )
    if msg.command == M.MAV_CMD_REQUEST_MESSAGE:
        caps = M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        version = M.MAVLink_autopilot_version_message(
            caps, 0, 0, 0, 0, b"\0" * 8, b"\0" * 8, b"\0" * 8, 0, 0, 0
        )
        return [ack, version]
    return [ack]


async def router_side(router: MavlinkLink, sysid: int) -> list[str]:
    """Be the autopilot and the ground station on one link; the companion's texts."""
    first: Received = await router.recv_match(
        lambda r: r.message.get_srcComponent() == 191, timeout_s=10
    )
    companion = first.addr  # it spoke first: now we know where it is
    x, y = start_cells(SCENARIO)[sysid - 1]
    lat, lon = GEO.cell_to_e7(int(x), int(y))
    router.send(packed(autopilot_heartbeat(), (sysid, 1)), companion)
    for msg in fixed():
        router.send(packed(msg, (sysid, 1)), companion)
    router.send(packed(position(lat, lon), (sysid, 1)), companion)
    start = MissionStart(
        mission_id=5,
        seed=0,
        steps=SCENARIO.steps,
        planner=Planner.HL_APF,
        scenario_hash=bytes.fromhex(scenario_hash(SCENARIO)),
        uav_count=SCENARIO.uavs.count,
        first_sysid=1,
    )
    texts: list[str] = []
    async with asyncio.timeout(15):
        while not any(t.startswith("HLAPF: mission 5") for t in texts):
            try:
                got = await router.recv_match(lambda r: True, timeout_s=0.5)
            except TimeoutError:
                router.send(packed(encoding.to_mavlink(start), (255, 190)), companion)
                continue
            msg = got.message
            for reply in answers(msg) if msg.get_srcComponent() == 191 else []:
                router.send(packed(reply, (sysid, 1)), companion)
            if msg.get_type() == "STATUSTEXT" and msg.get_srcComponent() == 191:
                texts.append(str(msg.text))
    return texts


@pytest.mark.parametrize("key", [None, SigningKey(bytes(32 * [7]))], ids=["unsigned", "signed"])
def test_behind_a_router_one_link_carries_the_autopilot_and_the_ground_station(
    key: SigningKey | None,
) -> None:
    async def main() -> list[str]:
        router = await open_link(
            "udpin:127.0.0.1:0", source_system=250, source_component=1, signing_key=key
        )
        port = router.local_address[1]
        launch = CompanionLaunch(
            config=CompanionConfig(scenario=SCENARIO, sysid=2),
            autopilot=parse_connection(f"udpout:127.0.0.1:{port}"),
            signing_key=key,
        )
        task = asyncio.create_task(run_companion(launch))
        try:
            return await router_side(router, 2)
        finally:
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)
            router.close()

    texts = asyncio.run(main())
    assert "HLAPF: mission 5 accepted" in texts


def test_an_autopilot_the_companion_cannot_fly_stops_it_with_exit_code_1() -> None:
    async def main() -> tuple[int, str, list[str]]:
        autopilot = await open_link("udpin:127.0.0.1:0", source_system=7, source_component=1)
        port = autopilot.local_address[1]
        child = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "vehicles",
            "attach",
            "--autopilot",
            f"udpout:127.0.0.1:{port}",
            "--sysid",
            "7",
            "--uavs",
            "2",
            "--steps",
            "5",
            stderr=subprocess.PIPE,
        )
        texts: list[str] = []
        try:
            first = await autopilot.recv_match(lambda r: True, timeout_s=20)
            px4 = packed(autopilot_heartbeat(autopilot=12), (7, 1))  # MAV_AUTOPILOT_PX4
            lat, lon = GEO.cell_to_e7(10, 0)
            autopilot.send(px4, first.addr)
            autopilot.send(packed(position(lat, lon), (7, 1)), first.addr)
            async with asyncio.timeout(20):
                while child.returncode is None:
                    try:
                        got = await autopilot.recv_match(lambda r: True, timeout_s=0.2)
                    except TimeoutError:
                        continue
                    if got.message.get_type() == "STATUSTEXT":
                        texts.append(str(got.message.text))
            assert child.stderr is not None
            err = (await child.stderr.read()).decode()
            return await child.wait(), err, texts
        finally:
            if child.returncode is None:
                child.kill()
                await child.wait()
            autopilot.close()

    code, err, texts = asyncio.run(main())
    assert code == 1, err
    assert "autopilot type 12 is not ArduPilot" in err
    assert any("not ArduPilot" in t for t in texts)

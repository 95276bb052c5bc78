"""No packet stops a vehicle: fuzzed in memory and over real sockets, spoofed, unsigned.

In memory the vehicle gets every fuzzed message as if its own ground station
sent it (the source check is the runner's), so even a trusted but broken
ground station cannot make it raise; every command still gets exactly one
COMMAND_ACK. Over loopback UDP a rogue socket sprays the same datagrams at a
running vehicle task, which must go on answering its ground station, refuse
what the rogue commands and never log a traceback.
"""

from __future__ import annotations

import asyncio
import logging
import random
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from wirefuzz import WireFuzzer

from protocol import codec
from protocol.connection import parse_connection
from protocol.link import open_link
from protocol.sansio import addressed_to
from protocol.signing import SigningKey
from scenarios import Scenario, load_scenario
from vehicles.mavlink.bench import VehicleBench
from vehicles.mavlink.commands import HANDLERS
from vehicles.mavlink.runner import VehicleLaunch, run_vehicle
from vehicles.mavlink.vehicle import VehicleConfig

pytestmark = [pytest.mark.fuzz]

SCENARIO = load_scenario("paper", uavs=2, steps=20)
KEY = SigningKey(bytes(range(32)))
MAV_STATE_FLIGHT_TERMINATION = 8
"""HEARTBEAT.system_status of a terminated aircraft."""


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return SCENARIO


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(seed=st.integers(min_value=0, max_value=2**32))
def test_any_message_from_its_own_ground_station_is_survived(seed: int, scenario: Scenario) -> None:
    rng = random.Random(seed)
    bench = VehicleBench(scenario, sysid=1, speedup=20.0)
    fuzz = WireFuzzer(rng, vehicle_sysids=(1,))
    parser = codec.make_mavlink(0, 0, robust=True)
    for _ in range(60):
        _, data = fuzz.datagram(rng.choice(("packet", "command", "private", "bundle")))
        for msg in codec.make_mavlink(0, 0, robust=True).parse_buffer(data) or []:
            if msg.get_type() == "BAD_DATA":
                continue
            replies = bench.vehicle.receive(msg, bench.now_s)
            packed = [parser.parse_buffer(codec.pack(codec.make_mavlink(1, 1), r)) for r in replies]
            acks = [r for r in replies if r.get_type() == "COMMAND_ACK"]
            echo = (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 1)  # its own, routed back
            ours = addressed_to(msg, 1, 1) and not echo
            if msg.get_type() in ("COMMAND_LONG", "COMMAND_INT") and ours:
                assert len(acks) == 1 and acks[0].command == msg.command, (msg, replies)
            assert all(p for p in packed)
        bench.advance(rng.choice((0.0, 0.05, 1.0)))


FLOATS = st.floats(width=32, allow_nan=True, allow_infinity=True)


@settings(
    max_examples=300,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    command=st.sampled_from(sorted(HANDLERS)) | st.integers(min_value=0, max_value=65535),
    params=st.lists(FLOATS, min_size=7, max_size=7),
    xy=st.tuples(st.integers(-(2**31), 2**31 - 1), st.integers(-(2**31), 2**31 - 1)),
    frame=st.integers(min_value=0, max_value=255),
    as_int=st.booleans(),
)
def test_every_command_with_any_parameters_gets_exactly_one_ack(
    command: int,
    params: list[float],
    xy: tuple[int, int],
    frame: int,
    as_int: bool,
    scenario: Scenario,
) -> None:
    bench = VehicleBench(scenario, sysid=1, speedup=20.0)
    m = codec.mavlink_module()
    if as_int:
        msg = m.MAVLink_command_int_message(1, 1, frame, command, 0, 0, *params[:4], *xy, params[6])
    else:
        msg = m.MAVLink_command_long_message(1, 1, command, 0, *params)
    replies = bench.send(msg)  # packed and parsed on both ways: what goes out must pack
    acks = [r for r in replies if r.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1 and replies[0] is acks[0] and acks[0].command == command
    bench.advance(2.0)  # and whatever it set up (an interval, a mode) runs on


async def _gcs_side(
    *, rogue_kinds: tuple[str, ...], key: SigningKey | None, seed: int, count: int
) -> dict[str, Any]:
    """A vehicle task on real sockets, its ground station here, a rogue spraying at it."""
    gcs = await open_link(
        "udpin:127.0.0.1:0", source_system=255, source_component=190, signing_key=key
    )
    launch = VehicleLaunch(
        configs=(VehicleConfig(sysid=1, scenario=SCENARIO, speedup=20.0),),
        connection=parse_connection(f"udpout:127.0.0.1:{gcs.local_address[1]}"),
        signing_key=key,
    )
    task = asyncio.create_task(run_vehicle(launch))
    rogue = await open_link("udpin:127.0.0.1:0", source_system=255, source_component=190)
    try:
        first = await gcs.recv_match(lambda r: r.message.get_type() == "HEARTBEAT", timeout_s=10)
        vehicle = first.addr
        fuzz = WireFuzzer(random.Random(seed), vehicle_sysids=(1,))
        m = codec.mavlink_module()
        for i in range(count):
            _, data = fuzz.datagram(rogue_kinds[i % len(rogue_kinds)])
            rogue.send(data, vehicle)
            if i % 50 == 0:
                # what a rogue would most like to do, spoofing the ground station's ids
                rogue.send(
                    m.MAVLink_command_long_message(1, 1, 185, 0, 1, 0, 0, 0, 0, 0, 0), vehicle
                )
                rogue.send(
                    m.MAVLink_command_long_message(1, 1, 400, 0, 1, 21196, 0, 0, 0, 0, 0), vehicle
                )
                await asyncio.sleep(0.001)
        await asyncio.sleep(0.3)
        gcs.send(m.MAVLink_command_long_message(1, 1, 512, 0, 0, 0, 0, 0, 0, 0, 0), vehicle)
        ack = await gcs.recv_match(
            lambda r: r.message.get_type() == "COMMAND_ACK" and r.message.command == 512,
            timeout_s=10,
        )
        beat = await gcs.recv_match(lambda r: r.message.get_type() == "HEARTBEAT", timeout_s=10)
        running = not task.done()
        return {
            "ack": ack.message.result,
            "status": beat.message.system_status,
            "armed": bool(beat.message.base_mode & 128),
            "running": running,
            "signing": None if gcs.signing is None else gcs.signing.stats,
        }
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        for link in (gcs, rogue):
            link.close()


def _tracebacks(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.exc_info and r.levelno >= logging.INFO]


@pytest.mark.integration
@pytest.mark.parametrize("key", [None, KEY], ids=["unsigned", "signed"])
def test_a_rogue_spraying_a_running_vehicle_changes_nothing(
    key: SigningKey | None, caplog: pytest.LogCaptureFixture
) -> None:
    kinds = ("garbage", "packet", "mutated", "command", "private", "bundle", "bad_signature")
    with caplog.at_level(logging.INFO):
        out = asyncio.run(
            asyncio.wait_for(_gcs_side(rogue_kinds=kinds, key=key, seed=7, count=1500), 60)
        )
    assert out["running"] and out["ack"] == 0  # still answering, REQUEST_MESSAGE accepted
    assert out["status"] != MAV_STATE_FLIGHT_TERMINATION and not out["armed"]
    assert _tracebacks(caplog) == []
    refused = [r.getMessage() for r in caplog.records if "refused" in r.getMessage()]
    stopped = [r.getMessage() for r in caplog.records if "vehicle 1 stopped" in r.getMessage()]
    assert refused and stopped
    if key is None:
        assert "only its ground station" in "\n".join(refused)
    else:
        assert "(signing is on)" in "\n".join(r.getMessage() for r in caplog.records)
        assert " 0 refused (signing)" not in stopped[0]

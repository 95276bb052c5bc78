"""The asyncio UDP link over real loopback sockets (127.0.0.1 only, ports from the OS)."""

from __future__ import annotations

import asyncio
import socket
import struct
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import pytest

from protocol import codec, encoding
from protocol.link import (
    MAX_DATAGRAM_BYTES,
    LinkClosedError,
    MavlinkLink,
    Received,
    join_packets,
    open_link,
)
from protocol.messages import SwarmState, TargetDetection
from protocol.tlog import read_tlog

pytestmark = [pytest.mark.integration, pytest.mark.timeout(20)]

GCS_SYSID, GCS_COMPID = 255, 190


def run(coro_fn: Callable[[], Awaitable[None]]) -> None:
    asyncio.run(asyncio.wait_for(coro_fn(), timeout=10))


def heartbeat() -> Any:
    m = codec.mavlink_module()
    return m.MAVLink_heartbeat_message(
        m.MAV_TYPE_FIXED_WING, m.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, m.MAV_STATE_ACTIVE, 3
    )


async def gcs_and_vehicles(
    count: int, tlog_path: Path | None = None
) -> tuple[MavlinkLink, list[MavlinkLink]]:
    gcs = await open_link(
        "udpin:127.0.0.1:0",
        source_system=GCS_SYSID,
        source_component=GCS_COMPID,
        tlog_path=tlog_path,
    )
    port = gcs.local_address[1]
    vehicles = [
        await open_link(f"udpout:127.0.0.1:{port}", source_system=i + 1, source_component=1)
        for i in range(count)
    ]
    return gcs, vehicles


def of_type(name: str) -> Callable[[Received], bool]:
    return lambda received: received.message.get_type() == name


async def nothing_arrives(link: MavlinkLink, wait_s: float = 0.15) -> bool:
    try:
        await asyncio.wait_for(link.recv(), timeout=wait_s)
    except TimeoutError:
        return True
    return False


def test_heartbeat_and_private_messages_both_ways() -> None:
    async def scenario() -> None:
        gcs, (vehicle,) = await gcs_and_vehicles(1)
        async with gcs, vehicle:
            vehicle.send(heartbeat())
            got = await gcs.recv_match(of_type("HEARTBEAT"), timeout_s=2)
            assert got.message.get_srcSystem() == 1
            assert got.addr == vehicle.local_address
            assert gcs.peers == {1: vehicle.local_address}

            detection = TargetDetection(
                mission_id=1,
                step=3,
                vehicle_id=1,
                target_id=7,
                lat_deg=32.1234567,
                lon_deg=118.7654321,
            )
            vehicle.send(encoding.to_mavlink(detection))
            got = await gcs.recv_match(of_type("HLAPF_TARGET_DETECTION"), timeout_s=2)
            assert encoding.from_mavlink(got.message) == detection

            # the ground station answers without knowing the address itself
            assert gcs.send(heartbeat()) == 1
            reply = await vehicle.recv_match(of_type("HEARTBEAT"), timeout_s=2)
            assert reply.message.get_srcSystem() == GCS_SYSID
            assert reply.message.get_srcComponent() == GCS_COMPID
            assert reply.addr == gcs.local_address
            assert gcs.stats.malformed_datagrams == 0
            assert vehicle.stats.messages_out == 2 and gcs.stats.messages_in == 2

    run(scenario)


def test_join_packets_fills_datagrams_in_order_up_to_the_limit() -> None:
    assert join_packets([b"a" * 600, b"b" * 600, b"c" * 600]) == [
        b"a" * 600 + b"b" * 600,
        b"c" * 600,
    ]
    assert join_packets([b"x" * 2000, b"y"]) == [b"x" * 2000, b"y"]  # too long: alone
    assert join_packets([]) == []


def test_send_many_joins_the_packets_of_many_sources_and_each_keeps_its_ids() -> None:
    async def scenario() -> None:
        gcs, (squadron,) = await gcs_and_vehicles(1)
        async with gcs, squadron:
            burst = [(heartbeat(), (sysid, 1)) for sysid in range(1, 81)]  # 80 x 21 bytes
            datagrams = squadron.send_many(burst)
            assert datagrams == -(-80 * 21 // MAX_DATAGRAM_BYTES) == 2
            got = [await gcs.recv_match(of_type("HEARTBEAT"), timeout_s=2) for _ in burst]
            assert [r.message.get_srcSystem() for r in got] == list(range(1, 81))
            assert squadron.stats.messages_out == 80 and squadron.stats.datagrams_out == 2
            assert gcs.stats.datagrams_in == 2 and gcs.stats.messages_in == 80

    run(scenario)


def test_a_corked_link_holds_its_sends_and_uncorks_them_in_order_in_one_datagram() -> None:
    async def scenario() -> None:
        gcs, (vehicle,) = await gcs_and_vehicles(1)
        async with gcs, vehicle:
            vehicle.send(heartbeat())
            await gcs.recv_match(of_type("HEARTBEAT"), timeout_s=2)
            addr = vehicle.local_address
            gcs.cork()
            for step in range(3):  # three calls: a packet, bytes, a burst
                state = SwarmState(
                    mission_id=1,
                    step=step,
                    first_uav=0,
                    cells=((step, 0),),
                    headings=(0,),
                    alive=(True,),
                    goals=(None,),
                )
                if step == 1:
                    gcs.send(gcs.pack(encoding.to_mavlink(state)), addr)
                elif step == 2:
                    gcs.send_many([(encoding.to_mavlink(state), None)], addr)
                else:
                    gcs.send(encoding.to_mavlink(state), addr)
            assert await nothing_arrives(vehicle)  # held
            assert gcs.stats.datagrams_out == 0
            gcs.uncork()
            got = [await vehicle.recv() for _ in range(3)]
            assert [encoding.from_mavlink(r.message).step for r in got] == [0, 1, 2]
            assert gcs.stats.datagrams_out == 1 and vehicle.stats.datagrams_in == 1
            gcs.uncork()  # nothing held: nothing sent
            assert gcs.stats.datagrams_out == 1

    run(scenario)


def test_drain_takes_the_rest_of_a_datagram_without_waiting() -> None:
    async def scenario() -> None:
        gcs, (vehicle,) = await gcs_and_vehicles(1)
        async with gcs, vehicle:
            vehicle.send_many([(heartbeat(), (sysid, 1)) for sysid in (1, 2, 3)])
            first = await gcs.recv()
            rest = gcs.drain(5)
            assert [r.message.get_srcSystem() for r in (first, *rest)] == [1, 2, 3]
            assert gcs.drain(5) == []
            vehicle.send_many([(heartbeat(), (sysid, 1)) for sysid in (4, 5, 6)])
            await gcs.recv()
            assert [r.message.get_srcSystem() for r in gcs.drain(1)] == [5]  # at most `limit`
        assert gcs.drain(5) != [] and gcs.drain(5) == []  # the last one, then the close
        with pytest.raises(LinkClosedError):
            await gcs.recv()

    run(scenario)


def test_skipped_message_ids_are_logged_and_counted_not_decoded(tmp_path: Path) -> None:
    async def scenario() -> None:
        gcs, (vehicle,) = await gcs_and_vehicles(1, tmp_path / "gcs.tlog")
        m = codec.mavlink_module()
        gcs.skip_msgids = frozenset({m.MAVLINK_MSG_ID_ATTITUDE})
        async with gcs, vehicle:
            attitude = m.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0, 0, 0)
            vehicle.send_many([(attitude, None), (heartbeat(), None), (attitude, None)])
            got = await gcs.recv_match(of_type("HEARTBEAT"), timeout_s=2)
            assert got.message.get_srcSystem() == 1
            assert await nothing_arrives(gcs)
            assert gcs.stats.skipped_messages == 2 and gcs.stats.messages_in == 1
            assert gcs.stats.malformed_datagrams == 0
        parser = codec.make_mavlink(0, 0, robust=True)
        logged = [
            parser.parse_buffer(r.packet)[0].get_type() for r in read_tlog(tmp_path / "gcs.tlog")
        ]
        assert sorted(logged) == ["ATTITUDE", "ATTITUDE", "HEARTBEAT"]

    run(scenario)


def test_udpin_routes_targeted_messages_and_broadcasts_the_rest() -> None:
    async def scenario() -> None:
        m = codec.mavlink_module()
        gcs, vehicles = await gcs_and_vehicles(3)
        try:
            for vehicle in vehicles:
                vehicle.send(heartbeat())
            for _ in vehicles:
                await gcs.recv_match(of_type("HEARTBEAT"), timeout_s=2)
            assert sorted(gcs.peers) == [1, 2, 3]

            command = m.MAVLink_command_long_message(
                2, 1, m.MAV_CMD_DO_SET_MODE, 0, 1, 15, 0, 0, 0, 0, 0
            )
            assert gcs.send(command) == 1
            got = await vehicles[1].recv_match(of_type("COMMAND_LONG"), timeout_s=2)
            assert got.message.target_system == 2
            assert await nothing_arrives(vehicles[0])
            assert await nothing_arrives(vehicles[2])

            assert gcs.send_to_system(3, heartbeat()) == 1
            await vehicles[2].recv_match(of_type("HEARTBEAT"), timeout_s=2)
            assert gcs.send_to_system(9, heartbeat()) == 0
            assert gcs.stats.unroutable_sends == 1

            position = SwarmState(
                mission_id=1,
                step=1,
                first_uav=1,
                cells=((4, 5),),
                headings=(2,),
                alive=(True,),
                goals=(None,),
            )
            assert gcs.broadcast(encoding.to_mavlink(position)) == 3
            for vehicle in vehicles:
                got = await vehicle.recv_match(of_type("HLAPF_SWARM_STATE"), timeout_s=2)
                assert encoding.from_mavlink(got.message) == position
        finally:
            gcs.close()
            for vehicle in vehicles:
                vehicle.close()

    run(scenario)


def test_udpin_with_no_peer_yet_sends_nothing() -> None:
    async def scenario() -> None:
        async with await open_link(
            "udpin:127.0.0.1:0", source_system=1, source_component=1
        ) as link:
            assert link.send(heartbeat()) == 0
            assert link.broadcast(heartbeat()) == 0
            assert link.stats.unroutable_sends == 2
            assert link.stats.datagrams_out == 0

    run(scenario)


def _unknown_id_packet() -> bytes:
    # well-framed MAVLink 2 packet with a message id nobody defined
    payload = b"\x01\x02\x03"
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, 42, 1, 54321 & 0xFFFF, 0)
    return header + payload + b"\x00\x00"


def test_malformed_datagrams_are_counted_not_fatal() -> None:
    async def scenario() -> None:
        m = codec.mavlink_module()
        async with await open_link(
            "udpin:127.0.0.1:0", source_system=GCS_SYSID, source_component=GCS_COMPID
        ) as gcs:
            good = codec.pack(codec.make_mavlink(7, 1), heartbeat())
            bad_crc = bytearray(good)
            bad_crc[-1] ^= 0xFF
            tick = codec.pack(codec.make_mavlink(7, 1), m.MAVLink_hlapf_tick_message(1, 2, 0, 0, 0))
            datagrams = [
                b"\x00garbage\xff" * 10,
                bytes(bad_crc),
                good[:-3],  # truncated
                b"",
                bytes(range(256)),
                _unknown_id_packet(),
                good + b"\x00trailing junk",
                tick,
            ]
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
                raw.bind(("127.0.0.1", 0))
                raw_addr = raw.getsockname()
                for datagram in datagrams:
                    raw.sendto(datagram, gcs.local_address)
                first = await gcs.recv()
                second = await gcs.recv()
            assert first.message.get_type() == "HEARTBEAT"  # the one before the junk
            assert second.message.get_type() == "HLAPF_TICK"
            assert gcs.stats.datagrams_in == len(datagrams)
            # garbage, bad CRC, truncated, empty, random bytes, trailing junk
            assert gcs.stats.malformed_datagrams == 6
            assert gcs.stats.unknown_messages == 1
            assert gcs.stats.messages_in == 2
            assert gcs.peers == {7: raw_addr}

    run(scenario)


def test_tlog_records_traffic_in_and_out(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "gcs.tlog"

    async def scenario() -> None:
        gcs, (vehicle,) = await gcs_and_vehicles(1, tlog_path=path)
        async with gcs, vehicle:
            vehicle.send(heartbeat())
            await gcs.recv_match(of_type("HEARTBEAT"), timeout_s=2)
            detection = TargetDetection(
                mission_id=1, step=1, vehicle_id=1, target_id=2, lat_deg=1.0, lon_deg=2.0
            )
            vehicle.send(encoding.to_mavlink(detection))
            await gcs.recv_match(of_type("HLAPF_TARGET_DETECTION"), timeout_s=2)
            gcs.send(heartbeat())
            await vehicle.recv_match(of_type("HEARTBEAT"), timeout_s=2)

    run(scenario)
    records = list(read_tlog(path))
    assert len(records) == 3
    parser = codec.make_mavlink(0, 0)
    messages = [parser.parse_buffer(record.packet)[0] for record in records]
    assert [msg.get_type() for msg in messages] == [
        "HEARTBEAT",
        "HLAPF_TARGET_DETECTION",
        "HEARTBEAT",
    ]
    assert [msg.get_srcSystem() for msg in messages] == [1, 1, GCS_SYSID]
    stamps = [record.timestamp_us for record in records]
    assert stamps == sorted(stamps) and stamps[0] > 1_600_000_000_000_000

    monkeypatch.setenv("MAVLINK20", "1")
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path), dialect="common")
    first = log.recv_match(type="HEARTBEAT")
    assert first is not None and first.get_srcSystem() == 1
    log.close()


def test_queue_overflow_drops_oldest() -> None:
    async def scenario() -> None:
        m = codec.mavlink_module()
        async with await open_link(
            "udpin:127.0.0.1:0", source_system=1, source_component=1, queue_size=2
        ) as link:
            sender = await open_link(
                f"udpout:127.0.0.1:{link.local_address[1]}", source_system=2, source_component=1
            )
            async with sender:
                for step in range(5):
                    sender.send(m.MAVLink_hlapf_tick_message(step, 1, 0, 0, 0))
                while link.stats.datagrams_in < 5:
                    await asyncio.sleep(0.01)
            kept = [(await link.recv()).message.step for _ in range(2)]
            assert kept == [3, 4]
            assert link.stats.dropped_messages == 3

    run(scenario)


def test_closed_link_stops_receivers() -> None:
    async def scenario() -> None:
        link = await open_link("udpin:127.0.0.1:0", source_system=1, source_component=1)
        waiter = asyncio.create_task(link.recv())
        await asyncio.sleep(0)
        link.close()
        with pytest.raises(LinkClosedError):
            await waiter
        with pytest.raises(LinkClosedError):
            await link.recv()
        with pytest.raises(LinkClosedError):
            link.send(heartbeat(), ("127.0.0.1", 9))
        assert [item async for item in link] == []

    run(scenario)


def test_localhost_resolves_to_ipv4_loopback() -> None:
    async def scenario() -> None:
        async with await open_link(
            "udpin:localhost:0", source_system=1, source_component=1
        ) as link:
            assert link.local_address[0] == "127.0.0.1"

    run(scenario)

"""The station's link: what it sends vehicles it has just heard (real UDP on loopback)."""

from __future__ import annotations

import asyncio
import contextlib
import socket
from typing import Any

from gcs.server.config import GCS_SYSTEM_ID, ServeConfig
from gcs.server.station import Station
from protocol import ardupilot, codec, encoding
from protocol.link import MavlinkLink, open_link
from protocol.messages import SquadronStatus
from protocol.states import AssignmentState


def test_a_vehicle_heard_first_gets_our_heartbeat_at_once_not_a_period_later() -> None:
    """Its GCS failsafe tracks us from our first HEARTBEAT: a ground station that died
    before its next 1 Hz beat would otherwise leave it unguarded."""

    async def main() -> list[str]:
        link = await open_link(
            "udpin:127.0.0.1:0", source_system=GCS_SYSTEM_ID, source_component=190
        )
        vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        vehicle.bind(("127.0.0.1", 0))
        vehicle.settimeout(0.0)
        try:
            station = Station(link, ServeConfig(heartbeat_period_s=3600.0))
            mav = codec.make_mavlink(1, 1)
            beat = codec.pack(mav, ardupilot.vehicle_heartbeat(15, armed=True))
            vehicle.sendto(beat, link.local_address)
            received = await asyncio.wait_for(link.recv(), timeout=5)
            station.dispatch(received)
            await asyncio.sleep(0.05)
            data, _ = vehicle.recvfrom(4096)  # no heartbeat loop runs: the answer is dispatch's
            parsed = codec.make_mavlink(0, 0).parse_buffer(data) or []
            return [f"{m.get_type()}:{m.get_srcSystem()}" for m in parsed]
        finally:
            vehicle.close()
            link.close()

    assert asyncio.run(main()) == [f"HEARTBEAT:{GCS_SYSTEM_ID}"]


async def _link_and_peers(n: int) -> tuple[MavlinkLink, list[socket.socket]]:
    """The station's link on a free loopback port, and `n` peers' sockets (non-blocking)."""
    link = await open_link("udpin:127.0.0.1:0", source_system=GCS_SYSTEM_ID, source_component=190)
    peers = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    for sock in peers:
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.0)
    return link, peers


def test_systems_heard_first_together_at_one_address_share_one_heartbeat() -> None:
    """A vehicle process's first datagram holds the HEARTBEATs of all its vehicles: one of ours
    answers them (each vehicle there receives it), not one each, which a process of 250 got
    250 times and delivered to every vehicle; another address gets its own."""

    async def main() -> tuple[list[int], list[int]]:
        link, (squadron, alone) = await _link_and_peers(2)
        try:
            station = Station(link, ServeConfig(heartbeat_period_s=3600.0))
            beats = b"".join(
                codec.pack(codec.make_mavlink(s, 1), ardupilot.vehicle_heartbeat(15, armed=True))
                for s in range(1, 11)
            )
            squadron.sendto(beats, link.local_address)
            alone.sendto(
                codec.pack(codec.make_mavlink(11, 1), ardupilot.vehicle_heartbeat(15, armed=True)),
                link.local_address,
            )
            await asyncio.sleep(0.05)  # both datagrams in
            first = await asyncio.wait_for(link.recv(), timeout=5)
            for received in [first, *link.drain(100)]:  # as the receive loop takes a burst
                station.dispatch(received)
            await asyncio.sleep(0.05)
            return [_heartbeats_at(squadron), _heartbeats_at(alone)]
        finally:
            squadron.close()
            alone.close()
            link.close()

    assert asyncio.run(main()) == [[GCS_SYSTEM_ID], [GCS_SYSTEM_ID]]


def _heartbeats_at(sock: socket.socket) -> list[int]:
    """The system ids of the HEARTBEATs waiting at `sock`."""
    got = []
    with contextlib.suppress(BlockingIOError):
        while True:
            data, _ = sock.recvfrom(4096)
            parsed = codec.make_mavlink(0, 0).parse_buffer(data) or []
            got += [m.get_srcSystem() for m in parsed if m.get_type() == "HEARTBEAT"]
    return got


class _Heard:
    """A listener that keeps the private messages (by the system they are filed under)."""

    def __init__(self) -> None:
        self.private_messages: list[tuple[int, Any]] = []

    def private(self, sysid: int, message: Any) -> None:
        self.private_messages.append((sysid, message))

    def statustext(self, sysid: int, severity: int, text: str) -> None: ...
    def lost(self, sysid: int) -> None: ...
    def arrived(self, sysid: int) -> None: ...
    def back(self, sysid: int) -> None: ...


def _squadron_status(*vehicles: int) -> SquadronStatus:
    n = len(vehicles)
    return SquadronStatus(
        mission_id=7,
        step=3,
        vehicle_ids=vehicles,
        cells=tuple((v, v + 1) for v in vehicles),
        heading_sectors=(2,) * n,
        alive=(True,) * n,
        field_magnitudes=(0.5,) * n,
        assignment_states=(AssignmentState.NONE,) * n,
        assignment_subareas=(None,) * n,
        detection_counts=(0,) * n,
        threat_counts=(0,) * n,
        move_tiers=(0,) * n,
    )


def test_a_squadron_status_speaks_only_for_the_vehicles_at_its_address() -> None:
    """Vehicles 1 and 2 share address A, vehicle 3 has B. From A, vehicle 2's status for 1 and
    2 is theirs; vehicle 1's for 2 alone is not (its sender is not among them); from B,
    vehicle 3's for 1, 2 and 3 is only 3's own."""

    async def main() -> tuple[list[tuple[int, int, int]], int]:
        link, (a, b) = await _link_and_peers(2)
        try:
            station = Station(link, ServeConfig(heartbeat_period_s=3600.0))
            heard = _Heard()
            station.listener = heard

            def packet(sysid: int, message: Any) -> bytes:
                return codec.pack(codec.make_mavlink(sysid, 1), message)

            def beat(sysid: int) -> bytes:
                return packet(sysid, ardupilot.vehicle_heartbeat(15, armed=True))

            a.sendto(beat(1) + beat(2), link.local_address)
            b.sendto(beat(3), link.local_address)
            a.sendto(packet(2, encoding.to_mavlink(_squadron_status(1, 2))), link.local_address)
            a.sendto(packet(1, encoding.to_mavlink(_squadron_status(2))), link.local_address)
            b.sendto(packet(3, encoding.to_mavlink(_squadron_status(1, 2, 3))), link.local_address)
            for _ in range(6):  # the heartbeats and the three statuses
                station.dispatch(await asyncio.wait_for(link.recv(), timeout=5))
            filed = [(s, m.vehicle_id, m.cell_x) for s, m in heard.private_messages]
            return filed, station.stats.foreign_entries
        finally:
            a.close()
            b.close()
            link.close()

    filed, foreign = asyncio.run(main())
    assert sorted(filed) == [(1, 1, 1), (2, 2, 2), (3, 3, 3)]
    assert foreign == 1 + 2

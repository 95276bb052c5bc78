"""The station's link: what it sends a vehicle it has just heard (real UDP on loopback)."""

from __future__ import annotations

import asyncio
import socket

from gcs.server.config import GCS_SYSTEM_ID, ServeConfig
from gcs.server.station import Station
from protocol import ardupilot, codec
from protocol.link import open_link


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

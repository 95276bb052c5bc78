"""The mission set-up, in order: discovery, announcement, priors (then `gcs.server.takeoff`).

docs/lockstep.md, Mission set-up. Each phase waits on `Flight.changed` or the
station's `changed` with a deadline, so nothing polls faster than events
arrive. A vehicle lost during set-up leaves the mission (the rest fly), and so
does a vehicle that refuses the scenario (`Flight.statustext`), does not answer
the announcement in time, or refuses or never acknowledges a set-up command:
one vehicle's fault (or one forged packet) never aborts the mission, and the
stderr report and serve.json name the vehicle and why. Only when no vehicle is
left is the mission aborted (`NoVehicleLeftError`).
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

from gcs.server.commands import wait_event
from gcs.server.errors import DiscoveryTimeoutError, NoVehicleLeftError
from gcs.server.flight import Flight
from gcs.server.roster import DropReason, key_name
from gcs.server.station import Station
from protocol.networks import keys_text
from protocol.peerlog import escape

_log = logging.getLogger("gcs.server")

DETAIL_CHARS = 600
"""How much of a vehicle's reason the abort quotes (a refusal is up to 400 characters of the
vehicle's text and a hint)."""
CONTESTED_RECHECK_S = 0.5
"""Discovery looks again this often whether a contested system id is settled."""


async def _wait(event: asyncio.Event, until_s: float, clock: Callable[[], float]) -> None:
    """Wait for `event` (then clear it) or the deadline, whichever comes first."""
    if await wait_event(event, until_s - clock()):
        event.clear()


async def discover(station: Station, flight: Flight, *, expect: int, timeout_s: float) -> None:
    """Wait for a HEARTBEAT-registered, live link from `expect` of the mission's system ids.

    A system id heartbeating from two addresses is contested and not counted
    until one of them falls silent (`gcs.server.fleet`). Vehicles of the
    mission that are not there when enough have come are out from step 0.
    Raises DiscoveryTimeoutError naming the missing (and contested) system ids.
    """
    clock = station.clock
    fleet = station.fleet
    deadline = clock() + timeout_s
    wanted = list(flight.roster.sysids)
    told: set[int] = set()
    while True:
        now = clock()
        contested = {s: fleet.contested(s, now) for s in wanted if s in fleet}
        contested = {s: rivals for s, rivals in contested.items() if rivals}
        for sysid, rivals in contested.items():
            if sysid not in told:
                told.add(sysid)
                _log.error(
                    "system id %d heartbeats from %s and from %s: not counted until one of "
                    "them falls silent",
                    sysid,
                    _address(fleet[sysid].address),
                    ", ".join(_address(a) for a in rivals),
                )
        present = [s for s in wanted if s in fleet and fleet[s].connected and s not in contested]
        if len(present) >= expect:
            break
        if now >= deadline:
            raise DiscoveryTimeoutError(
                [s for s in wanted if s not in present], timeout_s, contested=sorted(contested)
            )
        await _wait(station.changed, min(deadline, now + CONTESTED_RECHECK_S), clock)
    for sysid in wanted:
        if sysid not in present:
            uav = flight.roster.uav(sysid)
            assert uav is not None
            flight.drop(uav, 0, DropReason.LOST)
    _log.info("%d vehicle(s) present: system ids %s", len(present), keys_text(present))


async def rediscover(station: Station, flight: Flight, *, step: int, timeout_s: float) -> None:
    """A resumed mission (`gcs.server.checkpoint`): wait for the vehicles still in it, and
    for those out by the scenario's outage (alive, they come back at its end).

    Those in it not heard within `timeout_s` are out as lost from `step`, the
    step resumed at; with none left, NoVehicleLeftError. A vehicle that left
    as lost and is heard now comes back as any returning one does
    (`Flight.arrived`); it is not waited for.
    """
    clock = station.clock
    fleet = station.fleet
    deadline = clock() + timeout_s
    active = flight.active_sysids()
    wanted = [*active, *flight.outage_sysids()]
    while True:
        present = [s for s in wanted if s in fleet and fleet[s].connected]
        if len(present) == len(wanted) or clock() >= deadline:
            break
        await _wait(station.changed, deadline, clock)
    for sysid in active:
        if sysid not in present:
            drop_vehicle(
                flight,
                sysid,
                DropReason.LOST,
                f"not heard within {timeout_s:g} s of the resume",
                step=step,
            )
    any_left(flight, "the resume")
    _log.info(
        "%d vehicle(s) of the mission present: system ids %s", len(present), keys_text(present)
    )


async def announce(
    station: Station, flight: Flight, *, period_s: float, timeout_s: float, step: int = 0
) -> None:
    """Send HLAPF_MISSION_START (then the priors) until every vehicle answered.

    From here on no system id moves to another address (`FleetRegistry.freeze`).
    A vehicle that refuses the scenario leaves the mission (`Flight.statustext`),
    and so does one that has not answered within `timeout_s` (from `step`, the
    first step: 0, or the step a resumed mission starts at); with none left,
    NoVehicleLeftError. A vehicle of a resumed mission answers the same id
    without starting it again (docs/lockstep.md).
    """
    clock = station.clock
    flight.started = True
    station.fleet.freeze()
    deadline = clock() + timeout_s
    repeat_s = clock()
    while True:
        waiting = [s for s in flight.active_sysids() if s not in flight.answered]
        if not waiting:
            break
        now = clock()
        if now >= deadline:
            for sysid in waiting:
                drop_vehicle(
                    flight,
                    sysid,
                    DropReason.LOST,
                    f"no answer to HLAPF_MISSION_START within {timeout_s:g} s",
                    step=step,
                )
            break
        if now >= repeat_s:
            station.send_bundle(waiting, [flight.start])
            repeat_s = now + period_s
        await _wait(flight.changed, min(deadline, repeat_s), clock)
    any_left(flight, "the announcement")
    station.send_bundle(flight.active_sysids(), flight.priors)


def drop_vehicle(
    flight: Flight, sysid: int, reason: DropReason, detail: str, *, step: int = 0
) -> None:
    """Take system id `sysid` out of the mission during set-up (from `step`), with why."""
    uav = flight.roster.uav(sysid)
    if uav is not None:
        flight.drop(uav, step, reason, detail)


def any_left(flight: Flight, phase: str) -> None:
    """Raise NoVehicleLeftError when every vehicle has left the mission during `phase`."""
    if not flight.active_sysids():
        why = "; ".join(
            f"{key_name(d.sysid)}: {d.reason.value}"
            + (f" ({escape(d.detail, limit=DETAIL_CHARS)})" if d.detail else "")
            for d in flight.roster.dropouts
        )
        raise NoVehicleLeftError(f"no vehicle is left after {phase}: {why}")


def _address(address: tuple[str, int]) -> str:
    return f"{address[0]}:{address[1]}"

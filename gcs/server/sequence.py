"""The mission set-up, in order: discovery, announcement, priors (then `gcs.server.takeoff`).

docs/lockstep.md, Mission set-up. Each phase waits on `Flight.changed` or the
station's `changed` with a deadline, so nothing polls faster than events
arrive. A vehicle lost during set-up leaves the mission (the rest fly); a
vehicle that refuses the scenario, or refuses or never acknowledges a set-up
command while its link is up, aborts the mission with an error naming it,
because flying without it would hide a configuration fault from the operator.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

from gcs.server.errors import DiscoveryTimeoutError, SetupTimeoutError
from gcs.server.flight import Flight
from gcs.server.roster import DropReason
from gcs.server.station import Station
from gcs.server.waiting import wait_event

_log = logging.getLogger("gcs.server")


async def _wait(event: asyncio.Event, until_s: float, clock: Callable[[], float]) -> None:
    """Wait for `event` (then clear it) or the deadline, whichever comes first."""
    if await wait_event(event, until_s - clock()):
        event.clear()


async def discover(station: Station, flight: Flight, *, expect: int, timeout_s: float) -> None:
    """Wait for a HEARTBEAT-alive link from `expect` of the mission's system ids.

    Vehicles of the mission that are not there when enough have come are out
    from step 0. Raises DiscoveryTimeoutError naming the missing system ids.
    """
    clock = station.clock
    deadline = clock() + timeout_s
    wanted = list(flight.roster.sysids)
    while True:
        present = [s for s in wanted if s in station.fleet and station.fleet[s].connected]
        if len(present) >= expect:
            break
        if clock() >= deadline:
            raise DiscoveryTimeoutError([s for s in wanted if s not in present], timeout_s)
        await _wait(station.changed, deadline, clock)
    for sysid in wanted:
        if sysid not in present:
            uav = flight.roster.uav(sysid)
            assert uav is not None
            flight.drop(uav, 0, DropReason.LOST)
    _log.info("%d vehicle(s) present: system ids %s", len(present), _ids(present))


async def announce(station: Station, flight: Flight, *, period_s: float, timeout_s: float) -> None:
    """Send HLAPF_MISSION_START (then the priors) until every vehicle answered.

    A mismatching vehicle's STATUSTEXT raises ScenarioMismatchError from the
    receive loop; silence beyond `timeout_s` raises SetupTimeoutError.
    """
    clock = station.clock
    flight.started = True
    deadline = clock() + timeout_s
    repeat_s = clock()
    while True:
        waiting = [s for s in flight.active_sysids() if s not in flight.answered]
        if not waiting:
            break
        now = clock()
        if now >= deadline:
            raise SetupTimeoutError(
                f"no answer to HLAPF_MISSION_START within {timeout_s:g} s from system id(s) "
                f"{_ids(waiting)}"
            )
        if now >= repeat_s:
            station.send_bundle(waiting, [flight.start])
            repeat_s = now + period_s
        await _wait(flight.changed, min(deadline, repeat_s), clock)
    station.send_bundle(flight.active_sysids(), flight.priors)


def _ids(sysids: list[int]) -> str:
    return ", ".join(str(s) for s in sysids)

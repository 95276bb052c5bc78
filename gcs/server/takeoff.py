"""Take-off in the set-up: ArduPlane's way, a QuadPlane's, or none.

docs/hardware.md. ArduPlane takes MAV_CMD_NAV_TAKEOFF as a command only on a
QuadPlane (`GCS_MAVLINK_Plane::handle_command_MAV_CMD_NAV_TAKEOFF`: FAILED
otherwise); a fixed wing takes off in mode TAKEOFF: armed there, it climbs
to TKOFF_ALT and circles (`ModeTakeoff`, done 2 m below it). So
`Takeoff.MODE` reads TKOFF_ALT, sets TAKEOFF, arms (a refusal that may pass,
the pre-arm checks still waiting for the EKF, is retried until the take-off
deadline), waits for the climb (GLOBAL_POSITION_INT.relative_alt), saying
how far each aircraft got every few seconds, and only then sets GUIDED.
`Takeoff.COMMAND` is GUIDED, arm, NAV_TAKEOFF (QuadPlane, and the simulated
vehicles of `vehicles spawn --takeoff-command`); `Takeoff.NONE` is GUIDED and
arm for aircraft in the air already. A refusal that cannot pass, no answer,
or the deadline passed takes that vehicle out of the mission, naming it and
the command (`gcs.server.sequence.drop_vehicle`); the mission is aborted only
when no vehicle is left.
"""

from __future__ import annotations

import asyncio
import logging
import math

from gcs.server.config import Takeoff
from gcs.server.flight import Flight
from gcs.server.roster import DropReason
from gcs.server.sequence import any_left, drop_vehicle
from gcs.server.station import Station
from protocol import ardupilot, codec
from protocol.command import CommandDone, CommandOutcome, CommandRequest

_log = logging.getLogger("gcs.server")

TKOFF_ALT = "TKOFF_ALT"
DONE_BELOW_M = 2.0
"""ArduPlane ends the take-off this far below TKOFF_ALT (`ModeTakeoff::update`)."""
PARAM_RESEND_S = 1.0
PARAM_ATTEMPTS = 5
CLIMB_LOOK_S = 0.1
"""How often the climb is looked at (positions come with the station's packets)."""
ARM_RETRY_S = 1.0
"""A refused arming (pre-arm checks) is tried again this often."""
_MAY_PASS = frozenset({CommandOutcome.FAILED, CommandOutcome.TEMPORARILY_REJECTED})


class _LeavesError(Exception):
    """A vehicle's take-off cannot go on: it leaves the mission (reason, detail)."""

    def __init__(self, reason: DropReason, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason
        self.detail = detail


async def take_off(station: Station, flight: Flight, *, timeout_s: float) -> None:
    """Every active vehicle through the take-off of `ServeConfig.takeoff`, all at once.

    `timeout_s` bounds the set-up commands of `Takeoff.COMMAND` and
    `Takeoff.NONE`; `Takeoff.MODE` has `ServeConfig.takeoff_timeout_s`, as a
    climb takes the time it takes.
    """
    config = station.config
    method = config.takeoff
    bound_s = config.takeoff_timeout_s if method is Takeoff.MODE else timeout_s
    where: dict[int, str] = {}
    """System id -> how far its take-off got (named if the deadline passes)."""
    done: set[int] = set()
    what = "take-off" if method is Takeoff.MODE else "mode, arming and take-off"

    async def one(sysid: int) -> None:
        try:
            if method is Takeoff.MODE:
                if await _by_mode(station, flight, sysid, where):
                    done.add(sysid)
                return
            requests = [
                ardupilot.set_mode(sysid, ardupilot.PlaneMode.GUIDED),
                ardupilot.arm(sysid),
            ]
            if method is Takeoff.COMMAND:
                requests.append(ardupilot.takeoff(sysid, flight.plan.scenario.uavs.altitude_m))
            for request in requests:
                if not await command(station, request):
                    return
            done.add(sysid)
        except _LeavesError as out:
            drop_vehicle(flight, sysid, out.reason, out.detail)

    sysids = flight.active_sysids()
    try:
        async with asyncio.timeout(bound_s):
            await asyncio.gather(*(one(s) for s in sysids))
    except TimeoutError:
        for sysid in sysids:
            if sysid not in done and sysid in flight.active_sysids():
                got = where.get(sysid)
                drop_vehicle(
                    flight,
                    sysid,
                    DropReason.LOST,
                    f"{what} not done within {bound_s:g} s" + (f" ({got})" if got else ""),
                )
    any_left(flight, f"the {what}")


async def _by_mode(station: Station, flight: Flight, sysid: int, where: dict[int, str]) -> bool:
    """TKOFF_ALT, mode TAKEOFF, arm, climb, GUIDED; `where` says how far it got.

    True when done; False if the vehicle was lost meanwhile.
    """
    where[sysid] = f"reading {TKOFF_ALT}"
    target_m = await read_param(station, sysid, TKOFF_ALT)
    if target_m is None:
        raise _LeavesError(
            DropReason.LOST,
            f"no answer to PARAM_REQUEST_READ {TKOFF_ALT} in {PARAM_ATTEMPTS} attempts: "
            "the take-off altitude is unknown",
        )
    _log.info("system id %d: mode TAKEOFF to TKOFF_ALT %g m", sysid, target_m)
    where[sysid] = "setting mode TAKEOFF"
    if not await command(station, ardupilot.set_mode(sysid, ardupilot.PlaneMode.TAKEOFF)):
        return False
    where[sysid] = "arming (not yet accepted)"
    if not await _arm(station, sysid, where):
        return False
    where[sysid] = f"climbing to {target_m:g} m"
    if not await _climb(station, sysid, target_m):
        return False
    where[sysid] = "setting mode GUIDED"
    if not await command(station, ardupilot.set_mode(sysid, ardupilot.PlaneMode.GUIDED)):
        return False
    _log.info("system id %d: take-off done, GUIDED", sysid)
    where.pop(sysid, None)
    return True


async def _arm(station: Station, sysid: int, where: dict[int, str]) -> bool:
    """Arm, retrying while the autopilot says not yet (its pre-arm checks)."""
    request = ardupilot.arm(sysid)
    refusals = 0
    while True:
        done = await station.commander.run(request)
        if done is None:
            return False
        if done.outcome.accepted:
            if refusals:
                _log.info("system id %d armed after %d refusal(s)", sysid, refusals)
            return True
        if done.outcome not in _MAY_PASS:
            _refused(sysid, request, done)
        refusals += 1
        where[sysid] = f"arming refused {refusals} time(s), last {done.outcome.name}"
        if refusals == 1:
            _log.warning(
                "system id %d refused arming (%s): waiting for its pre-arm checks "
                "(its STATUSTEXT says why)",
                sysid,
                done.outcome.name,
            )
        await asyncio.sleep(ARM_RETRY_S)


async def _climb(station: Station, sysid: int, target_m: float) -> bool:
    """Wait until the aircraft is within `DONE_BELOW_M` of ``target_m``; False if lost."""
    clock = station.clock
    period_s = station.config.progress_period_s
    said_s = clock()
    started_s = said_s
    done_m = target_m - DONE_BELOW_M
    while True:
        link = station.fleet.get(sysid)
        if link is None or not link.connected:
            return False
        alt_m = link.position.relative_alt_m if link.position is not None else math.nan
        if alt_m >= done_m:
            return True
        now = clock()
        if now - said_s >= period_s:
            said_s = now
            height = "no position yet" if math.isnan(alt_m) else f"{alt_m:.0f} m"
            _log.info(
                "system id %d: climbing in TAKEOFF, %s of %g m after %.0f s",
                sysid,
                height,
                target_m,
                now - started_s,
            )
        await asyncio.sleep(CLIMB_LOOK_S)


async def read_param(station: Station, sysid: int, name: str) -> float | None:
    """A parameter of `sysid`'s autopilot by PARAM_REQUEST_READ, resent; None if no answer."""
    read = codec.message(
        "param_request_read", sysid, ardupilot.AUTOPILOT_COMPONENT, name.encode("ascii"), -1
    )
    for _ in range(PARAM_ATTEMPTS):
        station.send_to(sysid, read)
        value = await station.params.wait(sysid, name, PARAM_RESEND_S)
        if value is not None:
            return value
    return None


async def command(station: Station, request: CommandRequest) -> bool:
    """Run a set-up command until accepted; False if its vehicle was lost meanwhile."""
    sysid = request.target_system
    while True:
        done = await station.commander.run(request)
        if done is None:
            return False
        if done.outcome.accepted:
            return True
        if done.outcome is CommandOutcome.TIMED_OUT:
            link = station.fleet.get(sysid)
            if link is not None and not link.connected:
                return False
            raise _LeavesError(
                DropReason.LOST,
                f"no acknowledgement of {command_name(request.command)} in "
                f"{done.attempts} attempts although its link is up",
            )
        _refused(sysid, request, done)


def _refused(sysid: int, request: CommandRequest, done: CommandDone) -> None:
    name = command_name(request.command)
    hint = ""
    if request.command == codec.mavlink_module().MAV_CMD_NAV_TAKEOFF:
        hint = " (ArduPlane takes off by command only as a QuadPlane: use --takeoff mode)"
    raise _LeavesError(
        DropReason.REFUSED,
        f"answered {name} with {done.outcome.name} after {done.attempts} attempt(s){hint}",
    )


def command_name(command: int) -> str:
    """MAV_CMD_... name of a command id, for messages to the operator."""
    entry = codec.mavlink_module().enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"MAV_CMD {command}"

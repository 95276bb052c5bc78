"""The vehicle list of the live page: link state, last heartbeat, mode, armed, in the mission.

Read from the station's fleet registry (`gcs.server.fleet`) and the mission's
roster when a page is sent an update, never stored: what it shows is the
state at that moment, between steps too (discovery, a pause).
"""

from __future__ import annotations

from collections.abc import Collection

from gcs.server.fleet import Heartbeat
from gcs.server.flight import Flight
from gcs.server.roster import DropReason
from gcs.server.station import Station
from gcs.web.frames import Json
from protocol.ardupilot import CopterMode, PlaneMode

_COPTER_TYPES = frozenset({2, 3, 4, 13, 14, 15})
"""MAV_TYPE of multirotors and helicopters: their custom modes are ArduCopter's."""
_ARDUPILOT = 3
"""MAV_AUTOPILOT_ARDUPILOTMEGA."""
_CRITICAL = 5
"""MAV_STATE_CRITICAL; MAV_STATE_EMERGENCY is 6."""

OUT_STATES = {
    DropReason.FAILURE: "failed",
    DropReason.LOST: "lost",
    DropReason.REFUSED: "refused",
}
"""The map's UAV state for each way of leaving the mission."""


def mode_name(beat: Heartbeat) -> str:
    """The flight mode a person reads: ArduPilot's name for the custom mode, else its number."""
    if beat.autopilot == _ARDUPILOT:
        modes: type[PlaneMode] | type[CopterMode] = (
            CopterMode if beat.mav_type in _COPTER_TYPES else PlaneMode
        )
        try:
            return modes(beat.custom_mode).name
        except ValueError:
            pass
    return f"mode {beat.custom_mode}"


def in_failsafe(beat: Heartbeat | None) -> bool:
    """The autopilot says it is in trouble: state critical or emergency, or returning (RTL)."""
    if beat is None:
        return False
    if beat.system_status >= _CRITICAL:
        return True
    return beat.autopilot == _ARDUPILOT and mode_name(beat) == "RTL"


def failsafe_uavs(station: Station, flight: Flight) -> frozenset[int]:
    """UAVs of the mission whose latest HEARTBEAT says failsafe."""
    out = set()
    for u in range(flight.roster.uav_count):
        link = station.fleet.get(flight.roster.sysid(u))
        if link is not None and in_failsafe(link.heartbeat):
            out.add(u)
    return frozenset(out)


def out_states(flight: Flight, step: int, disabled: Collection[int]) -> dict[int, str]:
    """UAV -> why it is out of the mission at `step` (an operator's disable is "disabled")."""
    return {
        d.uav: "disabled" if d.uav in disabled else OUT_STATES[d.reason]
        for d in flight.roster.dropouts
        if d.step <= step
    }


def fleet_rows(station: Station, flight: Flight, disabled: Collection[int]) -> list[Json]:
    """One row per UAV of the mission, now."""
    now_s = station.clock()
    rows: list[Json] = []
    for u in range(flight.roster.uav_count):
        sysid = flight.roster.sysid(u)
        link = station.fleet.get(sysid)
        beat = None if link is None else link.heartbeat
        out = flight.roster.dropout(u)
        rows.append(
            {
                "uav": u,
                "sysid": sysid,
                "link": "not heard" if link is None else link.state.value,
                "address": None if link is None else f"{link.address[0]}:{link.address[1]}",
                "last_heard_s_ago": None
                if link is None
                else round(max(0.0, now_s - link.last_heard_s), 1),
                "mode": None if beat is None else mode_name(beat),
                "armed": None if beat is None else beat.armed,
                "failsafe": in_failsafe(beat),
                "out": None
                if out is None
                else {
                    "step": out.step,
                    "state": "disabled" if u in disabled else OUT_STATES[out.reason],
                    "detail": out.detail or None,
                },
            }
        )
    return rows

"""ArduPlane's flight modes as the vehicle reports and accepts them.

Why a table: a ground station reads the mode from HEARTBEAT.custom_mode and the
base_mode flags, and sets it with DO_SET_MODE / SET_MODE. Both must match
ArduPlane for MAVProxy and QGroundControl to show the right name, so the flags
follow ArduPlane's ``GCS_MAVLINK_Plane::base_mode`` (stick mixing on, its
default).
"""

from __future__ import annotations

from enum import Enum

from protocol.ardupilot import PlaneMode

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_MANUAL_INPUT_ENABLED = 64
MAV_MODE_FLAG_SAFETY_ARMED = 128


class Behaviour(Enum):
    """What the simulated airframe does in a mode when no lockstep mission steers it."""

    KEEP_HEADING = "keep heading"
    """Pilot modes: no pilot on the sticks, so the aircraft flies straight on."""
    LOITER = "loiter"
    """Circle the point where the mode was entered."""
    GUIDED = "guided"
    """Fly to the guided target (DO_REPOSITION, position target), then circle it."""
    RTL = "rtl"
    """Fly home and circle it."""
    AUTO = "auto"
    """Fly the uploaded mission."""
    TAKEOFF = "takeoff"
    """Climb to TKOFF_ALT on the current heading, then circle."""


BEHAVIOUR: dict[PlaneMode, Behaviour] = {
    PlaneMode.MANUAL: Behaviour.KEEP_HEADING,
    PlaneMode.CIRCLE: Behaviour.LOITER,
    PlaneMode.STABILIZE: Behaviour.KEEP_HEADING,
    PlaneMode.TRAINING: Behaviour.KEEP_HEADING,
    PlaneMode.ACRO: Behaviour.KEEP_HEADING,
    PlaneMode.FLY_BY_WIRE_A: Behaviour.KEEP_HEADING,
    PlaneMode.FLY_BY_WIRE_B: Behaviour.KEEP_HEADING,
    PlaneMode.CRUISE: Behaviour.KEEP_HEADING,
    PlaneMode.AUTOTUNE: Behaviour.KEEP_HEADING,
    PlaneMode.AUTO: Behaviour.AUTO,
    PlaneMode.RTL: Behaviour.RTL,
    PlaneMode.LOITER: Behaviour.LOITER,
    PlaneMode.TAKEOFF: Behaviour.TAKEOFF,
    PlaneMode.AVOID_ADSB: Behaviour.GUIDED,
    PlaneMode.GUIDED: Behaviour.GUIDED,
}
"""The modes this vehicle accepts; any other mode number is refused (MAV_RESULT_FAILED)."""

_MANUAL_MODES = frozenset({PlaneMode.MANUAL})
_NAVIGATION_MODES = frozenset(
    {
        PlaneMode.AUTO,
        PlaneMode.RTL,
        PlaneMode.LOITER,
        PlaneMode.GUIDED,
        PlaneMode.AVOID_ADSB,
        PlaneMode.CIRCLE,
        PlaneMode.TAKEOFF,
    }
)


def parse_mode(number: int) -> PlaneMode | None:
    """The supported mode with this custom mode number, or None."""
    try:
        mode = PlaneMode(number)
    except ValueError:
        return None
    return mode if mode in BEHAVIOUR else None


def base_mode(mode: PlaneMode, *, armed: bool) -> int:
    """HEARTBEAT.base_mode as ArduPlane sets it for ``mode``."""
    flags = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    if mode not in _MANUAL_MODES:
        flags |= MAV_MODE_FLAG_STABILIZE_ENABLED
    if mode in _NAVIGATION_MODES:
        flags |= MAV_MODE_FLAG_GUIDED_ENABLED
    if armed:
        flags |= MAV_MODE_FLAG_SAFETY_ARMED
    return flags

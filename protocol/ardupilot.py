"""The standard commands and messages we send, in ArduPilot's dialect of use.

Why a module: the ground station must drive a real ArduPilot the same way it
drives our mock vehicles, so every guided-mode command is built here once, with
ArduPilot's conventions (custom mode numbers, DO_REPOSITION in COMMAND_INT,
SET_POSITION_TARGET_GLOBAL_INT with type mask 3576), and the mock vehicles
interpret exactly these.
"""

from __future__ import annotations

import math
from enum import IntEnum

from protocol import codec
from protocol.codec import MavlinkMessage
from protocol.command import CommandInt, CommandLong

AUTOPILOT_COMPONENT = 1
"""MAV_COMP_ID_AUTOPILOT1: where commands to a vehicle go."""

GCS_COMPONENT = 190
"""MAV_COMP_ID_MISSIONPLANNER: the component id ground stations use."""

POSITION_ONLY_TYPE_MASK = 3576
"""SET_POSITION_TARGET_GLOBAL_INT type mask: use lat/lon/alt, ignore velocity,
acceleration, yaw and yaw rate (bits 3-8, 10, 11)."""

FORCE_ARM_MAGIC = 21196
"""param2 of MAV_CMD_COMPONENT_ARM_DISARM that overrides pre-arm checks."""


class PlaneMode(IntEnum):
    """ArduPlane custom mode numbers (HEARTBEAT.custom_mode, DO_SET_MODE param2)."""

    MANUAL = 0
    CIRCLE = 1
    STABILIZE = 2
    TRAINING = 3
    ACRO = 4
    FLY_BY_WIRE_A = 5
    FLY_BY_WIRE_B = 6
    CRUISE = 7
    AUTOTUNE = 8
    AUTO = 10
    RTL = 11
    LOITER = 12
    TAKEOFF = 13
    AVOID_ADSB = 14
    GUIDED = 15


class CopterMode(IntEnum):
    """ArduCopter custom mode numbers."""

    STABILIZE = 0
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    LAND = 9


def set_mode(
    target_system: int, custom_mode: int, *, target_component: int = AUTOPILOT_COMPONENT
) -> CommandLong:
    """MAV_CMD_DO_SET_MODE with an ArduPilot custom mode (e.g. ``PlaneMode.GUIDED``)."""
    m = codec.mavlink_module()
    return CommandLong(
        target_system=target_system,
        target_component=target_component,
        command=m.MAV_CMD_DO_SET_MODE,
        param1=float(m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
        param2=float(custom_mode),
    )


def arm(
    target_system: int,
    *,
    armed: bool = True,
    force: bool = False,
    target_component: int = AUTOPILOT_COMPONENT,
) -> CommandLong:
    """MAV_CMD_COMPONENT_ARM_DISARM: arm (or disarm), optionally bypassing checks."""
    m = codec.mavlink_module()
    return CommandLong(
        target_system=target_system,
        target_component=target_component,
        command=m.MAV_CMD_COMPONENT_ARM_DISARM,
        param1=1.0 if armed else 0.0,
        param2=float(FORCE_ARM_MAGIC) if force else 0.0,
    )


def takeoff(
    target_system: int,
    alt_m: float,
    *,
    pitch_deg: float = 0.0,
    target_component: int = AUTOPILOT_COMPONENT,
) -> CommandLong:
    """MAV_CMD_NAV_TAKEOFF to ``alt_m`` above home (param1 is the climb pitch for planes)."""
    m = codec.mavlink_module()
    return CommandLong(
        target_system=target_system,
        target_component=target_component,
        command=m.MAV_CMD_NAV_TAKEOFF,
        param1=pitch_deg,
        param7=alt_m,
    )


def do_reposition(
    target_system: int,
    *,
    lat_e7: int,
    lon_e7: int,
    alt_m: float,
    ground_speed_m_s: float = -1.0,
    yaw_deg: float = math.nan,
    loiter_radius_m: float = 0.0,
    change_mode: bool = True,
    frame: int | None = None,
    target_component: int = AUTOPILOT_COMPONENT,
) -> CommandInt:
    """MAV_CMD_DO_REPOSITION in COMMAND_INT: fly to a point (the CS assignment).

    ``ground_speed_m_s`` -1 and ``yaw_deg`` NaN leave those unchanged;
    ``change_mode`` lets the vehicle switch to GUIDED; ``frame`` defaults to
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (altitude above home).
    """
    m = codec.mavlink_module()
    flags = m.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE if change_mode else 0
    return CommandInt(
        target_system=target_system,
        target_component=target_component,
        command=m.MAV_CMD_DO_REPOSITION,
        frame=m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if frame is None else frame,
        param1=ground_speed_m_s,
        param2=float(flags),
        param3=loiter_radius_m,
        param4=yaw_deg,
        x=lat_e7,
        y=lon_e7,
        z=alt_m,
    )


def position_target(
    target_system: int,
    *,
    lat_e7: int,
    lon_e7: int,
    alt_m: float,
    time_boot_ms: int = 0,
    target_component: int = AUTOPILOT_COMPONENT,
) -> MavlinkMessage:
    """SET_POSITION_TARGET_GLOBAL_INT, position only (type mask 3576), relative altitude.

    The streaming alternative to DO_REPOSITION: no ack, resend it to keep the
    target fresh.
    """
    m = codec.mavlink_module()
    return codec.message(
        "set_position_target_global_int",
        time_boot_ms,
        target_system,
        target_component,
        m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        POSITION_ONLY_TYPE_MASK,
        lat_e7,
        lon_e7,
        alt_m,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    )


MAX_STREAM_RATE_HZ = 50
"""The fastest stream rate ArduPilot takes from REQUEST_DATA_STREAM (its SRx_* bound)."""


def request_data_stream(
    target_system: int, rate_hz: int, *, target_component: int = AUTOPILOT_COMPONENT
) -> MavlinkMessage:
    """REQUEST_DATA_STREAM for every stream group (MAV_DATA_STREAM_ALL) at `rate_hz`; 0 stops
    them (the HEARTBEAT goes on). What MAVProxy's `set streamrate` sends; ArduPilot sets
    the SRx_* rates of the link it came on, and answers nothing."""
    if not 0 <= rate_hz <= MAX_STREAM_RATE_HZ:
        raise ValueError(f"rate_hz: must be in 0..{MAX_STREAM_RATE_HZ}, got {rate_hz}")
    m = codec.mavlink_module()
    return codec.message(
        "request_data_stream",
        target_system,
        target_component,
        m.MAV_DATA_STREAM_ALL,
        rate_hz,
        1 if rate_hz else 0,
    )


def gcs_heartbeat() -> MavlinkMessage:
    """The HEARTBEAT a ground station sends at 1 Hz."""
    m = codec.mavlink_module()
    return codec.message(
        "heartbeat", m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE, 3
    )


def vehicle_heartbeat(
    custom_mode: int,
    *,
    armed: bool,
    mav_type: int | None = None,
    system_status: int | None = None,
) -> MavlinkMessage:
    """The HEARTBEAT an ArduPilot vehicle sends: custom mode, armed flag, fixed wing."""
    m = codec.mavlink_module()
    base_mode = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        base_mode |= m.MAV_MODE_FLAG_SAFETY_ARMED
    return codec.message(
        "heartbeat",
        m.MAV_TYPE_FIXED_WING if mav_type is None else mav_type,
        m.MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode,
        custom_mode,
        m.MAV_STATE_ACTIVE if system_status is None else system_status,
        3,
    )

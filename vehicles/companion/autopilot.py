"""What the companion knows of its autopilot: who it is, its mode, and where it is.

Charter: `AutopilotView` is fed every message from the autopilot's side and
keeps only the autopilot's own word: its system id (learned from its first
HEARTBEAT, unless one was insisted on), its type, mode, arming and state, its
GLOBAL_POSITION_INT turned into the planner's grid cell with `protocol.geo`,
and the capabilities of its AUTOPILOT_VERSION. Sans I/O: messages and
monotonic seconds in, answers out. The companion never guesses what the
autopilot does: it reads it here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocol import codec
from protocol.ardupilot import PlaneMode
from protocol.codec import MavlinkMessage
from protocol.geo import CellLookup, GridGeo, e7_to_deg
from protocol.heading import rad_to_sector, yaw_deg_to_rad

ARMED_FLAG = 128
"""MAV_MODE_FLAG_SAFETY_ARMED in HEARTBEAT.base_mode."""
_NO_HEADING = 65535
"""GLOBAL_POSITION_INT.hdg when the heading is unknown."""
GPS_FIX_3D = 3
"""GPS_RAW_INT.fix_type of a 3-D fix (4 DGPS, 5 RTK float, 6 RTK fixed are better)."""
AHRS_SENSOR = 0x200000
"""MAV_SYS_STATUS_AHRS: ArduPilot reports its EKF's health in this bit of SYS_STATUS."""
_NOT_AN_AUTOPILOT = frozenset({6, 18, 26, 27})
"""MAV_TYPE of systems that are never the aircraft: GCS, onboard controller, gimbal, ADS-B."""


@dataclass(frozen=True, slots=True)
class Beat:
    """The autopilot's latest HEARTBEAT."""

    mav_type: int
    """MAV_TYPE (1 fixed wing)."""
    autopilot: int
    """MAV_AUTOPILOT (3 ArduPilot)."""
    custom_mode: int
    """ArduPilot's mode number (Plane GUIDED 15)."""
    armed: bool
    """MAV_MODE_FLAG_SAFETY_ARMED."""
    system_status: int
    """MAV_STATE (8 flight termination)."""

    @property
    def mode_name(self) -> str:
        """The Plane mode's name, or its number."""
        try:
            return PlaneMode(self.custom_mode).name
        except ValueError:
            return f"mode {self.custom_mode}"

    @property
    def guided(self) -> bool:
        """In Plane's GUIDED mode, the only one the companion steers in."""
        return self.custom_mode == PlaneMode.GUIDED

    @property
    def terminated(self) -> bool:
        """MAV_STATE_FLIGHT_TERMINATION: the aircraft is down for good."""
        return self.system_status == int(codec.mavlink_module().MAV_STATE_FLIGHT_TERMINATION)


@dataclass(frozen=True, slots=True)
class Fix:
    """Where the aircraft is on the planner's grid."""

    cell: tuple[int, int]
    """The cell it is in (clamped into the grid)."""
    in_area: bool
    """Whether it is inside the scenario's area at all."""
    heading: int | None
    """Heading sector from its course (None: not known, e.g. standing still)."""
    lat_deg: float
    lon_deg: float
    relative_alt_m: float
    """Altitude above home."""
    boot_s: float = 0.0
    """The autopilot's time since boot when it was measured (time_boot_ms)."""


class AutopilotView:
    """The autopilot of one aircraft, as its messages describe it."""

    def __init__(self, geo: GridGeo, *, sysid: int | None = None, stale_s: float = 5.0) -> None:
        self.geo = geo
        self.sysid = sysid
        """The autopilot's system id: ours too (None until its first HEARTBEAT)."""
        self.component: int | None = None
        """The autopilot's component id (1 on ArduPilot)."""
        self.stale_s = stale_s
        """A position or heartbeat older than this is no longer believed."""
        self.beat: Beat | None = None
        self.beat_s: float | None = None
        self.position: Fix | None = None
        self.position_s: float | None = None
        self.capabilities: int | None = None
        """AUTOPILOT_VERSION.capabilities, once one came."""
        self.gps_fix_type: int | None = None
        """GPS_RAW_INT.fix_type (3: a 3-D fix; None: no GPS_RAW_INT yet)."""
        self.fix_s: float | None = None
        """When the first GPS_RAW_INT with a 3-D fix (or better) came."""
        self.positions_after_fix = 0
        """GLOBAL_POSITION_INTs received after that GPS_RAW_INT."""
        self.sensors_health: int | None = None
        """SYS_STATUS.onboard_control_sensors_health (None: no SYS_STATUS yet)."""
        self.sensors_present: int | None = None
        """SYS_STATUS.onboard_control_sensors_present."""

    def is_autopilot(self, msg: MavlinkMessage) -> bool:
        """Whether ``msg`` comes from the autopilot (adopting it on its first HEARTBEAT)."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if self.component is None:
            if msg.get_type() != "HEARTBEAT" or not _is_aircraft(msg):
                return False
            if self.sysid is not None and src[0] != self.sysid:
                return False
            self.sysid, self.component = src
        return src == (self.sysid, self.component)

    def receive(self, msg: MavlinkMessage, now_s: float) -> bool:
        """Take in a message; False when it is not the autopilot's."""
        if not self.is_autopilot(msg):
            return False
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.beat = Beat(
                mav_type=int(msg.type),
                autopilot=int(msg.autopilot),
                custom_mode=int(msg.custom_mode),
                armed=bool(msg.base_mode & ARMED_FLAG),
                system_status=int(msg.system_status),
            )
            self.beat_s = now_s
        elif kind == "GLOBAL_POSITION_INT":
            self.position = self._fix(msg)
            self.position_s = now_s
            if self.fix_s is not None:
                self.positions_after_fix += 1
        elif kind == "AUTOPILOT_VERSION":
            self.capabilities = int(msg.capabilities)
        elif kind == "GPS_RAW_INT":
            self.gps_fix_type = int(msg.fix_type)
            if self.gps_fix_type >= GPS_FIX_3D and self.fix_s is None:
                self.fix_s = now_s
        elif kind == "SYS_STATUS":
            self.sensors_present = int(msg.onboard_control_sensors_present)
            self.sensors_health = int(msg.onboard_control_sensors_health)
        return True

    def ekf_healthy(self) -> bool | None:
        """SYS_STATUS's AHRS bit (ArduPilot: the EKF is healthy); None before a SYS_STATUS."""
        if self.sensors_health is None:
            return None
        return bool(self.sensors_health & AHRS_SENSOR)

    def position_after_fix(self) -> bool:
        """A GLOBAL_POSITION_INT came after the 3-D fix: the first one that can be believed."""
        return self.positions_after_fix > 0

    def _fix(self, msg: MavlinkMessage) -> Fix:
        lat, lon = e7_to_deg(int(msg.lat)), e7_to_deg(int(msg.lon))
        found: CellLookup = self.geo.latlon_to_cell(lat, lon)
        heading: int | None = None
        if int(msg.hdg) != _NO_HEADING:
            heading = int(rad_to_sector(yaw_deg_to_rad(msg.hdg / 100.0)))
        elif math.hypot(msg.vx, msg.vy) > 0:  # course over ground from NED velocity
            heading = int(rad_to_sector(math.atan2(msg.vx, msg.vy)))
        return Fix(
            cell=(found.ix, found.iy),
            in_area=found.in_bounds,
            heading=heading,
            lat_deg=lat,
            lon_deg=lon,
            relative_alt_m=msg.relative_alt / 1000.0,
            boot_s=int(msg.time_boot_ms) / 1000.0,
        )

    def fix(self, now_s: float) -> Fix | None:
        """The latest position, unless it is stale."""
        if self.position is None or self.position_s is None:
            return None
        return self.position if now_s - self.position_s <= self.stale_s else None

    def alive(self, now_s: float) -> bool:
        """Whether the autopilot's HEARTBEAT is recent."""
        return self.beat_s is not None and now_s - self.beat_s <= self.stale_s

    def has_capability(self, name: str) -> bool | None:
        """Whether AUTOPILOT_VERSION lists MAV_PROTOCOL_CAPABILITY_<name> (None: not known)."""
        if self.capabilities is None:
            return None
        flag = getattr(codec.mavlink_module(), f"MAV_PROTOCOL_CAPABILITY_{name}")
        return bool(self.capabilities & flag)


def _is_aircraft(msg: MavlinkMessage) -> bool:
    """A HEARTBEAT of an autopilot (not a ground station, companion, gimbal...)."""
    m = codec.mavlink_module()
    return int(msg.autopilot) != m.MAV_AUTOPILOT_INVALID and int(msg.type) not in _NOT_AN_AUTOPILOT

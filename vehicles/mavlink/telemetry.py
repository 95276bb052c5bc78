"""What the vehicle streams and answers on request: the messages and their rates.

Why ArduPilot's stream groups: ground stations set rates either per message
(MAV_CMD_SET_MESSAGE_INTERVAL, the modern way) or per group
(REQUEST_DATA_STREAM, which MAVProxy still sends on connecting; the SR0_*
parameters). Both work here as in ArduPilot: a per-message interval overrides
its group's rate, and an interval of 0 returns the message to its group.

`Telemetry` builds each message from the autopilot's state; `StreamSchedule`
says which are due when. Neither reads a clock: times are passed in.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from protocol import codec
from protocol.codec import MavlinkMessage
from protocol.geo import GridGeo, deg_to_e7
from protocol.heading import sector_to_yaw_deg
from scenarios.model import Scenario
from vehicles.mavlink.autopilot import Autopilot
from vehicles.mavlink.modes import Behaviour, base_mode

HEARTBEAT = 0
SYS_STATUS = 1
SYSTEM_TIME = 2
GPS_RAW_INT = 24
ATTITUDE = 30
GLOBAL_POSITION_INT = 33
MISSION_CURRENT = 42
VFR_HUD = 74
AUTOPILOT_VERSION = 148
HOME_POSITION = 242
EXTENDED_SYS_STATE = 245

STREAM_GROUPS: dict[str, tuple[int, tuple[int, ...]]] = {
    "SR0_EXT_STAT": (2, (SYS_STATUS, GPS_RAW_INT, MISSION_CURRENT)),
    "SR0_POSITION": (6, (GLOBAL_POSITION_INT,)),
    "SR0_EXTRA1": (10, (ATTITUDE,)),
    "SR0_EXTRA2": (11, (VFR_HUD,)),
    "SR0_EXTRA3": (12, (SYSTEM_TIME,)),
}
"""Rate parameter -> (MAV_DATA_STREAM id, messages), as ArduPilot groups them."""

MAV_DATA_STREAM_ALL = 0
HEARTBEAT_INTERVAL_S = 1.0

_SENSOR_NAMES = (
    "3D_GYRO",
    "3D_ACCEL",
    "3D_MAG",
    "ABSOLUTE_PRESSURE",
    "DIFFERENTIAL_PRESSURE",
    "GPS",
    "ANGULAR_RATE_CONTROL",
    "ATTITUDE_STABILIZATION",
    "YAW_POSITION",
    "Z_ALTITUDE_CONTROL",
    "XY_POSITION_CONTROL",
    "MOTOR_OUTPUTS",
)
"""SYS_STATUS sensors a simulated fixed-wing has (all present, enabled and healthy)."""
_CAPABILITY_NAMES = (
    "PARAM_FLOAT",
    "PARAM_ENCODE_C_CAST",
    "MISSION_INT",
    "COMMAND_INT",
    "SET_POSITION_TARGET_GLOBAL_INT",
    "FLIGHT_TERMINATION",
    "MAVLINK2",
    "MISSION_FENCE",
    "MISSION_RALLY",
)
"""AUTOPILOT_VERSION capabilities this vehicle has (a subset of ArduPilot's)."""


def _flags(prefix: str, names: tuple[str, ...]) -> int:
    m = codec.mavlink_module()
    value = 0
    for name in names:
        value |= int(getattr(m, prefix + name))
    return value


FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (0 << 8) | 0
"""ArduPlane 4.5.0, type DEV: the interface this vehicle emulates (see docs/vehicles.md)."""
MIDDLEWARE_SW_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | 0
"""This package's version, 0.1.0."""
BANK_PER_TURN_RAD = math.radians(30.0)
"""Roll shown for one 45-degree turn per step (a coordinated turn of a small UAV)."""


def _uint32(value: float) -> int:
    return int(value) & 0xFFFF_FFFF


def _yaw_rad(heading: int) -> float:
    """Compass yaw in -pi..pi from a grid heading."""
    yaw = math.radians(sector_to_yaw_deg(heading))
    return yaw - 2.0 * math.pi if yaw > math.pi else yaw


@dataclass(frozen=True, slots=True)
class Clock:
    """The times one message is built at."""

    now_s: float
    """Monotonic wall time."""
    boot_s: float
    """Monotonic wall time at boot."""
    sim_s: float
    """Simulated time (for the interpolated position)."""
    unix_s: float
    """Wall-clock time since the Unix epoch (SYSTEM_TIME)."""

    @property
    def boot_ms(self) -> int:
        """Simulated milliseconds since boot, as uint32 (SITL counts simulated time)."""
        return _uint32(self.sim_s * 1000.0)


class Telemetry:
    """Builds the standard messages of one vehicle from its autopilot."""

    def __init__(
        self, *, sysid: int, scenario: Scenario, geo: GridGeo, autopilot: Autopilot
    ) -> None:
        self.sysid = sysid
        self.scenario = scenario
        self.geo = geo
        self.autopilot = autopilot
        self.interpolate: Callable[[], bool] = lambda: autopilot.flying
        """Whether the position moves smoothly between cells (off while lockstep holds it)."""
        m = codec.mavlink_module()
        self._m = m
        self._sensors = _flags("MAV_SYS_STATUS_SENSOR_", _SENSOR_NAMES) | _flags(
            "MAV_SYS_STATUS_",
            ("AHRS", "PREARM_CHECK"),  # the EKF, the pre-arm checks: passing
        )
        self._capabilities = _flags("MAV_PROTOCOL_CAPABILITY_", _CAPABILITY_NAMES)
        self._builders: dict[int, Callable[[Clock], MavlinkMessage]] = {
            HEARTBEAT: self.heartbeat,
            SYS_STATUS: self.sys_status,
            SYSTEM_TIME: self.system_time,
            GPS_RAW_INT: self.gps_raw_int,
            ATTITUDE: self.attitude,
            GLOBAL_POSITION_INT: self.global_position_int,
            MISSION_CURRENT: self.mission_current,
            VFR_HUD: self.vfr_hud,
            AUTOPILOT_VERSION: self.autopilot_version,
            HOME_POSITION: self.home_position,
            EXTENDED_SYS_STATE: self.extended_sys_state,
        }

    @property
    def message_ids(self) -> frozenset[int]:
        """Messages this vehicle can send on request or at an interval."""
        return frozenset(self._builders)

    def build(self, msg_id: int, clock: Clock) -> MavlinkMessage | None:
        """Message ``msg_id`` now, or None if this vehicle does not send it."""
        builder = self._builders.get(msg_id)
        return builder(clock) if builder is not None else None

    # --- where and how the aircraft is --------------------------------------------

    def _latlon_e7(self, clock: Clock) -> tuple[int, int]:
        lat, lon = self.autopilot.position_latlon(clock.sim_s, interpolate=self.interpolate())
        return deg_to_e7(lat), deg_to_e7(lon)

    def _ground_speed_m_s(self) -> float:
        return self.scenario.uavs.speed_m_s if self.autopilot.flying else 0.0

    def _alt_m(self, clock: Clock) -> float:
        self.autopilot.climb.update(clock.sim_s)
        return self.autopilot.climb.alt_m

    # --- the messages ---------------------------------------------------------------

    def heartbeat(self, clock: Clock) -> MavlinkMessage:
        """HEARTBEAT as ArduPlane sends it."""
        m, ap = self._m, self.autopilot
        if ap.terminated:
            status = m.MAV_STATE_FLIGHT_TERMINATION
        elif ap.armed:
            status = m.MAV_STATE_ACTIVE
        else:
            status = m.MAV_STATE_STANDBY
        return codec.message(
            "heartbeat",
            m.MAV_TYPE_FIXED_WING,
            m.MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode(ap.mode, armed=ap.armed),
            int(ap.mode),
            status,
            3,
        )

    def sys_status(self, clock: Clock) -> MavlinkMessage:
        """SYS_STATUS: every simulated sensor present and healthy, a full battery."""
        sensors = self._sensors
        return codec.message(
            "sys_status", sensors, sensors, sensors, 50, 12600, -1, 100, 0, 0, 0, 0, 0, 0
        )

    def system_time(self, clock: Clock) -> MavlinkMessage:
        """SYSTEM_TIME: Unix time and time since boot."""
        return codec.message("system_time", int(clock.unix_s * 1e6), clock.boot_ms)

    def gps_raw_int(self, clock: Clock) -> MavlinkMessage:
        """GPS_RAW_INT: a 3-D fix at the aircraft's position."""
        lat, lon = self._latlon_e7(clock)
        alt_mm = round((self.scenario.origin.alt_m + self._alt_m(clock)) * 1000.0)
        cog_cdeg = round(sector_to_yaw_deg(self.autopilot.heading) * 100.0) % 36000
        return codec.message(
            "gps_raw_int",
            int((clock.now_s - clock.boot_s) * 1e6),
            3,
            lat,
            lon,
            alt_mm,
            121,
            200,
            round(self._ground_speed_m_s() * 100.0),
            cog_cdeg,
            12,
        )

    def attitude(self, clock: Clock) -> MavlinkMessage:
        """ATTITUDE: level, banked while turning, yaw along the grid heading."""
        ap = self.autopilot
        roll = -ap.last_turn * BANK_PER_TURN_RAD if ap.flying else 0.0
        return codec.message(
            "attitude", clock.boot_ms, roll, 0.0, _yaw_rad(ap.heading), 0.0, 0.0, 0.0
        )

    def global_position_int(self, clock: Clock) -> MavlinkMessage:
        """GLOBAL_POSITION_INT: position, altitudes, NED velocity, heading."""
        ap = self.autopilot
        lat, lon = self._latlon_e7(clock)
        alt_m = self._alt_m(clock)
        yaw = math.radians(sector_to_yaw_deg(ap.heading))
        speed_cm_s = self._ground_speed_m_s() * 100.0
        return codec.message(
            "global_position_int",
            clock.boot_ms,
            lat,
            lon,
            round((self.scenario.origin.alt_m + alt_m) * 1000.0),
            round(alt_m * 1000.0),
            round(speed_cm_s * math.cos(yaw)),
            round(speed_cm_s * math.sin(yaw)),
            round(-ap.climb.climb_m_s * 100.0),
            round(sector_to_yaw_deg(ap.heading) * 100.0) % 36000,
        )

    def mission_current(self, clock: Clock) -> MavlinkMessage:
        """MISSION_CURRENT: the current item of the uploaded mission."""
        ap = self.autopilot
        nav_items = max(len(ap.mission) - 1, 0)
        in_auto = ap.behaviour is Behaviour.AUTO
        if nav_items == 0:
            total, state = 0xFFFF, 1  # MISSION_STATE_NO_MISSION
        else:
            total, state = nav_items, 3 if in_auto else 2  # ACTIVE / NOT_STARTED
        return codec.message("mission_current", ap.mission_seq, total, state, 1 if in_auto else 2)

    def vfr_hud(self, clock: Clock) -> MavlinkMessage:
        """VFR_HUD: airspeed, ground speed, heading, throttle, altitude, climb."""
        ap = self.autopilot
        speed = self._ground_speed_m_s()
        alt_m = self._alt_m(clock)
        return codec.message(
            "vfr_hud",
            speed,
            speed,
            round(sector_to_yaw_deg(ap.heading)) % 360,
            60 if ap.flying else 0,
            self.scenario.origin.alt_m + alt_m,
            ap.climb.climb_m_s,
        )

    def autopilot_version(self, clock: Clock) -> MavlinkMessage:
        """AUTOPILOT_VERSION: what the vehicle can do (MAVLink 2, INT commands, ...)."""
        return codec.message(
            "autopilot_version",
            self._capabilities,
            FLIGHT_SW_VERSION,
            MIDDLEWARE_SW_VERSION,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0,
            0,
            self.sysid,
            [0] * 18,
        )

    def home_position(self, clock: Clock) -> MavlinkMessage:
        """HOME_POSITION: the start cell's centre on the ground."""
        lat, lon = self.geo.cell_to_e7(*self.autopilot.home_cell)
        return codec.message(
            "home_position",
            lat,
            lon,
            round(self.scenario.origin.alt_m * 1000.0),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            int((clock.now_s - clock.boot_s) * 1e6),
        )

    def extended_sys_state(self, clock: Clock) -> MavlinkMessage:
        """EXTENDED_SYS_STATE: on the ground, taking off or in the air."""
        ap = self.autopilot
        if not ap.airborne:
            landed = 1  # MAV_LANDED_STATE_ON_GROUND
        elif ap.climb.climb_m_s > 0 and ap.climb.alt_m < ap.takeoff_alt_m:
            landed = 3  # MAV_LANDED_STATE_TAKEOFF
        else:
            landed = 2  # MAV_LANDED_STATE_IN_AIR
        return codec.message("extended_sys_state", 0, landed)


class StreamSchedule:
    """Which messages are due when, from group rates and per-message intervals."""

    def __init__(self, group_rates_hz: dict[str, float], now_s: float) -> None:
        self._group_interval: dict[int, float | None] = {HEARTBEAT: HEARTBEAT_INTERVAL_S}
        self._override: dict[int, float | None] = {}
        self._next: dict[int, float] = {HEARTBEAT: now_s}
        for name, rate_hz in group_rates_hz.items():
            self.set_group_rate(name, rate_hz, now_s)

    def interval_s(self, msg_id: int) -> float | None:
        """The interval of ``msg_id``; None when it is not streamed."""
        if msg_id in self._override:
            return self._override[msg_id]
        return self._group_interval.get(msg_id)

    def set_group_rate(self, name: str, rate_hz: float, now_s: float) -> None:
        """A stream group's rate (an SR0_* parameter); 0 stops it."""
        _, members = STREAM_GROUPS[name]
        for msg_id in members:
            self._group_interval[msg_id] = 1.0 / rate_hz if rate_hz > 0 else None
            self._reschedule(msg_id, now_s)

    def set_interval_us(self, msg_id: int, interval_us: float, now_s: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 stops, 0 returns to the default, else the interval."""
        if interval_us == 0:
            self._override.pop(msg_id, None)
        elif interval_us < 0:
            self._override[msg_id] = None
        else:
            self._override[msg_id] = interval_us / 1e6
        self._reschedule(msg_id, now_s)

    def interval_us(self, msg_id: int) -> int:
        """MESSAGE_INTERVAL's interval_us: -1 when not streamed."""
        interval = self.interval_s(msg_id)
        return -1 if interval is None else round(interval * 1e6)

    def _reschedule(self, msg_id: int, now_s: float) -> None:
        if self.interval_s(msg_id) is None:
            self._next.pop(msg_id, None)
        else:
            self._next[msg_id] = now_s  # a new rate starts at once

    @property
    def deadline_s(self) -> float | None:
        """When the next message is due."""
        return min(self._next.values(), default=None)

    def due(self, now_s: float) -> list[int]:
        """The messages due at ``now_s``, each scheduled again one interval later."""
        out = []
        for msg_id, when in list(self._next.items()):
            if when > now_s:
                continue
            interval = self.interval_s(msg_id)
            assert interval is not None
            out.append(msg_id)
            when += interval
            self._next[msg_id] = when if when > now_s else now_s + interval
        return sorted(out)

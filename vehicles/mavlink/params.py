"""The parameter protocol over a small set of real ArduPlane parameters.

Why these: ground stations read the whole list on connecting (MAVProxy,
QGroundControl) and some look for particular names (SYSID_THISMAV above all).
Every parameter here is an ArduPilot name and does what it does there, on this
simulated airframe; there are no placeholders. Values travel as floats cast
from the integer types, ArduPilot's convention (MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT).

Protocol as ArduPilot answers it: PARAM_REQUEST_LIST gets every PARAM_VALUE in
index order; PARAM_REQUEST_READ by index (>= 0) or by name; PARAM_SET answers
with the value now held, which is the old one if the new one was refused (out
of range, read-only). A name the vehicle does not have gets no answer.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from protocol import codec
from protocol.codec import MavlinkMessage
from scenarios.model import Scenario
from vehicles.mavlink.failsafe import FailsafeParams

MAV_PARAM_TYPE_INT8 = 2
MAV_PARAM_TYPE_INT16 = 4
MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9

_INTEGER_TYPES = frozenset({MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_INT32})


@dataclass(frozen=True, kw_only=True, slots=True)
class ParamSpec:
    """One parameter: name, type, range and meaning."""

    name: str
    """ArduPilot parameter name (at most 16 characters)."""
    default: float
    """Value at boot."""
    param_type: int
    """MAV_PARAM_TYPE of the value."""
    min_value: float
    """Smallest value PARAM_SET may set."""
    max_value: float
    """Largest value PARAM_SET may set."""
    read_only: bool = False
    """PARAM_SET is refused (the value is a property of the simulated airframe)."""
    doc: str = ""
    """What it does here."""


def vehicle_params(*, sysid: int, scenario: Scenario, speedup: float) -> tuple[ParamSpec, ...]:
    """The parameter set of one vehicle."""
    alt_m = scenario.uavs.altitude_m
    return (
        ParamSpec(
            name="SYSID_THISMAV",
            default=sysid,
            param_type=MAV_PARAM_TYPE_INT16,
            min_value=1,
            max_value=255,
            doc="this vehicle's system id; a new value applies after a restart, as in ArduPilot",
        ),
        ParamSpec(
            name="SYSID_MYGCS",
            default=255,
            param_type=MAV_PARAM_TYPE_INT16,
            min_value=1,
            max_value=255,
            doc="system id of the ground station the lockstep mission must come from",
        ),
        ParamSpec(
            name="AIRSPEED_CRUISE",
            default=scenario.uavs.speed_m_s,
            param_type=MAV_PARAM_TYPE_REAL32,
            min_value=scenario.uavs.speed_m_s,
            max_value=scenario.uavs.speed_m_s,
            read_only=True,
            doc="cruise airspeed, m/s: the scenario's, one cell per decision step",
        ),
        ParamSpec(
            name="AIRSPEED_MIN",
            default=0.5 * scenario.uavs.speed_m_s,
            param_type=MAV_PARAM_TYPE_REAL32,
            min_value=1.0,
            max_value=1000.0,
            doc="slowest airspeed DO_CHANGE_SPEED may ask for, m/s (the grid airframe still "
            "flies one cell per step)",
        ),
        ParamSpec(
            name="AIRSPEED_MAX",
            default=1.5 * scenario.uavs.speed_m_s,
            param_type=MAV_PARAM_TYPE_REAL32,
            min_value=1.0,
            max_value=1000.0,
            doc="fastest airspeed DO_CHANGE_SPEED may ask for, m/s",
        ),
        ParamSpec(
            name="ARMING_CHECK",
            default=1,
            param_type=MAV_PARAM_TYPE_INT32,
            min_value=0,
            max_value=2**31 - 1,
            doc="pre-arm checks to run (1: all); the simulated aircraft passes every one, so "
            "it arms with any value",
        ),
        ParamSpec(
            name="FENCE_ENABLE",
            default=0,
            param_type=MAV_PARAM_TYPE_INT8,
            min_value=0,
            max_value=0,
            read_only=True,
            doc="no geofence: the airframe never leaves the scenario's area (constraint C_b)",
        ),
        ParamSpec(
            name="TKOFF_ALT",
            default=alt_m,
            param_type=MAV_PARAM_TYPE_REAL32,
            min_value=1.0,
            max_value=10000.0,
            doc="take-off altitude above home, m, when MAV_CMD_NAV_TAKEOFF gives none",
        ),
        ParamSpec(
            name="RTL_ALTITUDE",
            default=alt_m,
            param_type=MAV_PARAM_TYPE_REAL32,
            min_value=-1.0,
            max_value=10000.0,
            doc="altitude above home of the return home, m; -1 keeps the current altitude",
        ),
        ParamSpec(
            name="WP_RADIUS",
            default=90,
            param_type=MAV_PARAM_TYPE_INT16,
            min_value=1,
            max_value=32767,
            doc="a waypoint is reached within this distance, m (or in its cell)",
        ),
        ParamSpec(
            name="SIM_SPEEDUP",
            default=speedup,
            param_type=MAV_PARAM_TYPE_REAL32,
            min_value=0.01,
            max_value=10000.0,
            doc="simulated seconds per wall-clock second outside a lockstep mission",
        ),
        *failsafe_params(),
        *(
            ParamSpec(
                name=name,
                default=rate_hz,
                param_type=MAV_PARAM_TYPE_INT16,
                min_value=0,
                max_value=50,
                doc=f"stream rate, Hz, of {what}",
            )
            for name, rate_hz, what in (
                ("SR0_EXT_STAT", 1, "SYS_STATUS, GPS_RAW_INT, MISSION_CURRENT"),
                ("SR0_POSITION", 2, "GLOBAL_POSITION_INT"),
                ("SR0_EXTRA1", 2, "ATTITUDE"),
                ("SR0_EXTRA2", 1, "VFR_HUD"),
                ("SR0_EXTRA3", 1, "SYSTEM_TIME"),
            )
        ),
    )


def failsafe_params() -> tuple[ParamSpec, ...]:
    """ArduPlane's GCS failsafe parameters (`vehicles.mavlink.failsafe`), with our defaults."""
    d = FailsafeParams()
    return (
        ParamSpec(
            name="FS_GCS_ENABL",
            default=d.enabled,
            param_type=MAV_PARAM_TYPE_INT8,
            min_value=0,
            max_value=2,
            doc="ground-station failsafe: 0 off, 1 (or 2) on the loss of SYSID_MYGCS's HEARTBEAT",
        ),
        ParamSpec(
            name="FS_SHORT_ACTN",
            default=d.short_action,
            param_type=MAV_PARAM_TYPE_INT8,
            min_value=0,
            max_value=4,
            doc="short failsafe: 0 none in AUTO/GUIDED/LOITER, 1 CIRCLE (loiter), 2 FBWA, "
            "3 disabled, 4 FBWB",
        ),
        ParamSpec(
            name="FS_SHORT_TIMEOUT",
            default=d.short_timeout_s,
            param_type=MAV_PARAM_TYPE_REAL32,
            min_value=1.0,
            max_value=100.0,
            doc="seconds without the ground station's HEARTBEAT before the short failsafe",
        ),
        ParamSpec(
            name="FS_LONG_ACTN",
            default=d.long_action,
            param_type=MAV_PARAM_TYPE_INT8,
            min_value=0,
            max_value=5,
            doc="long failsafe: 0 continue in AUTO/GUIDED (else RTL), 1 RTL, 2 FBWA, "
            "3 parachute (none: nothing), 4 AUTO, 5 AUTOLAND (none: RTL)",
        ),
        ParamSpec(
            name="FS_LONG_TIMEOUT",
            default=d.long_timeout_s,
            param_type=MAV_PARAM_TYPE_REAL32,
            min_value=1.0,
            max_value=300.0,
            doc="seconds without the ground station's HEARTBEAT before the long failsafe; "
            "until then a lockstep mission is held for a ground station that comes back",
        ),
    )


def _name(value: object) -> str:
    if isinstance(value, bytes | bytearray):
        value = bytes(value).split(b"\0", 1)[0].decode("ascii", "replace")
    return str(value).rstrip("\0")


class ParamTable:
    """The values of one vehicle's parameters and the protocol that reads and sets them."""

    def __init__(
        self,
        specs: tuple[ParamSpec, ...],
        *,
        on_change: Callable[[str, float], None] | None = None,
    ) -> None:
        self._specs = {spec.name: spec for spec in specs}
        self._order = [spec.name for spec in specs]
        self._values = {spec.name: float(spec.default) for spec in specs}
        self._on_change = on_change

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def names(self) -> list[str]:
        """Parameter names in index order."""
        return list(self._order)

    def set(self, name: str, value: float) -> bool:
        """Set a value as PARAM_SET would; False (and unchanged) when refused."""
        spec = self._specs.get(name)
        if spec is None or spec.read_only or not math.isfinite(value):
            return False
        if spec.param_type in _INTEGER_TYPES:
            value = float(round(value))
        if not spec.min_value <= value <= spec.max_value:
            return False
        changed = value != self._values[name]
        self._values[name] = value
        if changed and self._on_change is not None:
            self._on_change(name, value)
        return True

    def receive(self, msg: MavlinkMessage) -> list[MavlinkMessage]:
        """PARAM_VALUE answers to a PARAM_REQUEST_LIST, PARAM_REQUEST_READ or PARAM_SET."""
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            return [self.value_message(name) for name in self._order]
        if kind == "PARAM_REQUEST_READ":
            if msg.param_index >= 0:
                if msg.param_index >= len(self._order):
                    return []
                return [self.value_message(self._order[msg.param_index])]
            name = _name(msg.param_id)
            return [self.value_message(name)] if name in self._values else []
        if kind == "PARAM_SET":
            name = _name(msg.param_id)
            if name not in self._values:
                return []
            self.set(name, float(msg.param_value))
            return [self.value_message(name)]
        return []

    def value_message(self, name: str) -> MavlinkMessage:
        """The PARAM_VALUE of one parameter."""
        spec = self._specs[name]
        return codec.message(
            "param_value",
            param_id=name.encode("ascii"),
            param_value=self._values[name],
            param_type=spec.param_type,
            param_count=len(self._order),
            param_index=self._order.index(name),
        )

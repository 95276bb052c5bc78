"""Mission items and plans: the MISSION_ITEM_INT payload as a typed value.

Why its own module: the ground station builds plans and the vehicle stores
them; both need the item type without the transfer state machines
(``protocol.mission``, ``protocol.mission_server``).

ArduPilot's convention: in a MISSION-type plan item 0 is home; ``with_home``
builds an upload in that shape.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

from protocol import checks, codec
from protocol.codec import MavlinkMessage

MAV_MISSION_ACCEPTED = 0
MAV_MISSION_ERROR = 1
MAV_MISSION_NO_SPACE = 4
MAV_MISSION_INVALID = 5
MAV_MISSION_INVALID_SEQUENCE = 13
MAV_MISSION_DENIED = 14
MAV_MISSION_OPERATION_CANCELLED = 15
MAV_MISSION_TYPE_ALL = 255
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_CMD_NAV_WAYPOINT = 16
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
"""Frames whose x/y are latitude/longitude (degE7 in MISSION_ITEM_INT, degrees in MISSION_ITEM)."""


class MissionType(IntEnum):
    """MAV_MISSION_TYPE: which plan a transfer is about."""

    MISSION = 0
    FENCE = 1
    RALLY = 2


def _param(name: str, value: float) -> float:
    result = float(value)
    if math.isinf(result):  # NaN is meaningful ("unchanged"), infinities are not
        raise ValueError(f"{name}: must be finite or NaN, got {result}")
    return result


@dataclass(frozen=True, kw_only=True, slots=True)
class MissionItem:
    """One MISSION_ITEM_INT; in global frames x/y are latitude/longitude in degE7."""

    seq: int
    """Position in the plan, 0-based (0 is home in a MISSION plan)."""
    frame: int
    """MAV_FRAME of x, y, z (0: global AMSL, 3: global relative to home)."""
    command: int
    """MAV_CMD (16: NAV_WAYPOINT)."""
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    """Latitude in degE7 (global frames) or local x in 1e-4 m."""
    y: int = 0
    """Longitude in degE7 (global frames) or local y in 1e-4 m."""
    z: float = 0.0
    """Altitude in metres in the frame's datum."""
    autocontinue: bool = True
    """Continue to the next item when this one completes."""

    def __post_init__(self) -> None:
        p = type(self).__name__
        object.__setattr__(self, "seq", checks.check_uint(f"{p}.seq", self.seq, 16))
        object.__setattr__(self, "frame", checks.check_uint(f"{p}.frame", self.frame, 8))
        object.__setattr__(self, "command", checks.check_uint(f"{p}.command", self.command, 16))
        for name in ("param1", "param2", "param3", "param4"):
            object.__setattr__(self, name, _param(f"{p}.{name}", getattr(self, name)))
        object.__setattr__(self, "x", checks.check_int(f"{p}.x", self.x, 32))
        object.__setattr__(self, "y", checks.check_int(f"{p}.y", self.y, 32))
        object.__setattr__(self, "z", checks.check_float32(f"{p}.z", self.z))
        object.__setattr__(self, "autocontinue", bool(self.autocontinue))

    def to_message(
        self,
        *,
        target_system: int,
        target_component: int,
        mission_type: int = MissionType.MISSION,
    ) -> MavlinkMessage:
        """The MISSION_ITEM_INT carrying this item."""
        fields = self._fields(target_system, target_component, mission_type)
        return codec.message("mission_item_int", x=self.x, y=self.y, **fields)

    def to_float_message(
        self,
        *,
        target_system: int,
        target_component: int,
        mission_type: int = MissionType.MISSION,
    ) -> MavlinkMessage:
        """The legacy MISSION_ITEM (x/y in degrees) carrying this item, for MISSION_REQUEST."""
        scale = 1e7 if self.frame in GLOBAL_FRAMES else 1e4
        fields = self._fields(target_system, target_component, mission_type)
        return codec.message("mission_item", x=self.x / scale, y=self.y / scale, **fields)

    def _fields(
        self, target_system: int, target_component: int, mission_type: int
    ) -> dict[str, float | int]:
        """Every field of MISSION_ITEM(_INT) but x and y."""
        return {
            "target_system": target_system,
            "target_component": target_component,
            "seq": self.seq,
            "frame": self.frame,
            "command": self.command,
            "current": 0,
            "autocontinue": int(self.autocontinue),
            "param1": self.param1,
            "param2": self.param2,
            "param3": self.param3,
            "param4": self.param4,
            "z": self.z,
            "mission_type": int(mission_type),
        }

    @classmethod
    def from_message(cls, msg: MavlinkMessage) -> MissionItem:
        """The item in a parsed MISSION_ITEM_INT or legacy MISSION_ITEM (x/y in degrees, or
        metres in local frames, as ArduPilot converts them); ValueError names a bad field."""
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM":
            scale = 1e7 if msg.frame in GLOBAL_FRAMES else 1e4
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ValueError(f"MISSION_ITEM {msg.seq}: x/y must be finite, got {x}, {y}")
            x, y = round(x * scale), round(y * scale)
        return cls(
            seq=msg.seq,
            frame=msg.frame,
            command=msg.command,
            param1=msg.param1,
            param2=msg.param2,
            param3=msg.param3,
            param4=msg.param4,
            x=x,
            y=y,
            z=msg.z,
            autocontinue=bool(msg.autocontinue),
        )


def home_item(*, lat_e7: int, lon_e7: int, alt_m: float) -> MissionItem:
    """Item 0 of an ArduPilot mission: home, a NAV_WAYPOINT in the global (AMSL) frame."""
    return MissionItem(
        seq=0, frame=MAV_FRAME_GLOBAL, command=MAV_CMD_NAV_WAYPOINT, x=lat_e7, y=lon_e7, z=alt_m
    )


def waypoint(*, seq: int, lat_e7: int, lon_e7: int, alt_m: float) -> MissionItem:
    """A NAV_WAYPOINT at ``alt_m`` above home."""
    return MissionItem(
        seq=seq,
        frame=MAV_FRAME_GLOBAL_RELATIVE_ALT,
        command=MAV_CMD_NAV_WAYPOINT,
        x=lat_e7,
        y=lon_e7,
        z=alt_m,
    )


def numbered(items: Sequence[MissionItem], start: int = 0) -> tuple[MissionItem, ...]:
    """The items with ``seq`` renumbered start, start+1, ..."""
    return tuple(dataclasses.replace(item, seq=start + i) for i, item in enumerate(items))


def with_home(home: MissionItem, items: Sequence[MissionItem]) -> tuple[MissionItem, ...]:
    """An upload in ArduPilot's shape: ``home`` as item 0, then ``items`` from 1."""
    return (dataclasses.replace(home, seq=0), *numbered(items, start=1))

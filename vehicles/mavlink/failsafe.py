"""Loss of the ground station: ArduPlane's GCS failsafe, short then long (FS_GCS_ENABL).

Charter: `GcsFailsafe` watches the HEARTBEATs of the vehicle's ground station
(SYSID_MYGCS) and says, in ArduPlane's words and modes, what the aircraft
does when they stop: after FS_SHORT_TIMEOUT seconds the short failsafe
(FS_SHORT_ACTN, here CIRCLE by default: it loiters where it is), after
FS_LONG_TIMEOUT seconds the long one (FS_LONG_ACTN, RTL by default: it flies
home). Heard again during the short stage, the aircraft gets the mode back
that it had (if the failsafe's mode still stands); after the long one it
stays as it is, until the ground station changes the mode, as ArduPlane
does. Sans I/O: times in, decisions out. The simulated vehicle
(`vehicles.mavlink.vehicle`) applies them to its autopilot; the companion
(`vehicles.companion`) commands a real autopilot into them.

The action tables are ArduPlane's `failsafe_short_on_event` and
`failsafe_long_on_event` (ArduPlane/events.cpp) for the modes this airframe
has, with two differences documented in docs/vehicles.md: ArduPlane takes the
short failsafe from the RC link only and the GCS failsafe from
FS_LONG_TIMEOUT alone, while here the loss of the ground station runs both
stages (the loiter is what the swarm wants first); and there is no parachute
(FS_LONG_ACTN 3 does nothing, as ArduPlane without one) and no AUTOLAND (5 is
RTL, ArduPlane's fallback).

Tracking starts with the first HEARTBEAT heard (ArduPlane: "only after having
received the first heartbeat from the primary GCS"), so a vehicle waiting for
its ground station never fails safe.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from protocol.ardupilot import PlaneMode

FS_GCS_OFF = 0
"""FS_GCS_ENABL 0: no GCS failsafe."""

_SHORT_NO_CHANGE = frozenset({PlaneMode.AUTO, PlaneMode.GUIDED, PlaneMode.LOITER})
"""Where FS_SHORT_ACTN 0 changes nothing (elsewhere it is CIRCLE)."""
_SHORT_IGNORED = frozenset({PlaneMode.CIRCLE, PlaneMode.RTL})
"""Modes in which FS_SHORT_ACTN is ignored."""
_LONG_AUTO_MODES = frozenset({PlaneMode.AUTO, PlaneMode.GUIDED, PlaneMode.AVOID_ADSB})
"""Where FS_LONG_ACTN 0 continues (elsewhere, from a pilot mode or a loiter, it is RTL)."""
_SHORT_ACTIONS = {1: PlaneMode.CIRCLE, 2: PlaneMode.FLY_BY_WIRE_A, 4: PlaneMode.FLY_BY_WIRE_B}
_LONG_ACTIONS = {1: PlaneMode.RTL, 2: PlaneMode.FLY_BY_WIRE_A, 4: PlaneMode.AUTO, 5: PlaneMode.RTL}


class Stage(Enum):
    """How long the ground station has been silent."""

    NONE = "none"
    SHORT = "short"
    """Past FS_SHORT_TIMEOUT."""
    LONG = "long"
    """Past FS_LONG_TIMEOUT: the vehicle gives up what the ground station asked of it."""


@dataclass(frozen=True, kw_only=True)
class FailsafeParams:
    """The failsafe's parameters (ArduPlane names; defaults: docs/vehicles.md)."""

    enabled: int = 1
    """FS_GCS_ENABL: 0 off, 1 heartbeat, 2 heartbeat (and RSSI, which has no radio here).
    ArduPlane's 3 (in AUTO only) is not offered: the swarm flies GUIDED."""
    short_action: int = 1
    """FS_SHORT_ACTN: 0 none in AUTO/GUIDED/LOITER (else CIRCLE), 1 CIRCLE, 2 FBWA,
    3 disabled, 4 FBWB."""
    short_timeout_s: float = 5.0
    """FS_SHORT_TIMEOUT, seconds (the ground station's own link timeout)."""
    long_action: int = 1
    """FS_LONG_ACTN: 0 continue in AUTO/GUIDED (else RTL), 1 RTL, 2 FBWA (glide),
    3 parachute (none fitted: nothing), 4 AUTO, 5 AUTOLAND (none: RTL)."""
    long_timeout_s: float = 60.0
    """FS_LONG_TIMEOUT, seconds: how long a vehicle holds its mission for a ground station
    that may come back."""


@dataclass(frozen=True, slots=True)
class Entered:
    """A failsafe stage began: switch to `mode` (None: no change), say `text`."""

    stage: Stage
    mode: PlaneMode | None
    text: str


@dataclass(frozen=True, slots=True)
class Cleared:
    """The ground station is heard again: switch to `mode` (None: stay), say `text`."""

    stage: Stage
    """The stage it was in."""
    mode: PlaneMode | None
    text: str


def short_mode(action: int, mode: PlaneMode) -> PlaneMode | None:
    """The mode the short failsafe switches to from `mode`, or None (no change)."""
    if mode in _SHORT_IGNORED or action == 3:
        return None
    if action == 0:
        return None if mode in _SHORT_NO_CHANGE else PlaneMode.CIRCLE
    return _SHORT_ACTIONS.get(action)


def long_mode(action: int, mode: PlaneMode) -> PlaneMode | None:
    """The mode the long failsafe switches to from `mode`, or None (no change)."""
    if mode is PlaneMode.RTL:
        return PlaneMode.AUTO if action == 4 else None
    if action == 3:
        return None  # parachute: none fitted
    if action == 0:
        return None if mode in _LONG_AUTO_MODES else PlaneMode.RTL
    return _LONG_ACTIONS.get(action)


class GcsFailsafe:
    """The GCS failsafe of one vehicle."""

    def __init__(self, params: FailsafeParams | None = None) -> None:
        self.params = params or FailsafeParams()
        self.stage = Stage.NONE
        self.heard_s: float | None = None
        """When the ground station's HEARTBEAT last came (None: never)."""
        self._saved: PlaneMode | None = None
        """The mode before the short failsafe changed it."""
        self._set: PlaneMode | None = None
        """The mode the short failsafe set."""

    @property
    def deadline_s(self) -> float | None:
        """When `poll` next has something to decide (None: nothing pending)."""
        p = self.params
        if self.heard_s is None or p.enabled == FS_GCS_OFF or self.stage is Stage.LONG:
            return None
        if self.stage is Stage.NONE and p.short_timeout_s < p.long_timeout_s:
            return self.heard_s + p.short_timeout_s
        return self.heard_s + p.long_timeout_s

    def heard(self, now_s: float, mode: PlaneMode) -> Cleared | None:
        """The ground station's HEARTBEAT at `now_s`, the aircraft in `mode`."""
        self.heard_s = now_s if self.heard_s is None else max(self.heard_s, now_s)
        stage, self.stage = self.stage, Stage.NONE
        if stage is Stage.NONE:
            return None
        if stage is Stage.LONG:
            return Cleared(stage, None, "GCS Failsafe Off")
        restore = self._saved if self._set is not None and mode is self._set else None
        self._saved = self._set = None
        text = "GCS Short Failsafe Cleared"
        if restore is not None:
            text += f": {restore.name} restored"
        return Cleared(stage, restore, text)

    def poll(self, now_s: float, mode: PlaneMode) -> Entered | None:
        """The stage the silence has reached by `now_s`, if it changed."""
        due = self.deadline_s
        p = self.params
        if due is None or now_s < due:
            return None
        assert self.heard_s is not None
        if now_s >= self.heard_s + p.long_timeout_s:
            self.stage = Stage.LONG
            target = long_mode(p.long_action, mode)
            shown = (target or mode).name
            return Entered(Stage.LONG, target, f"GCS Failsafe On: {shown}")
        self.stage = Stage.SHORT
        target = short_mode(p.short_action, mode)
        self._saved, self._set = (mode, target) if target is not None else (None, None)
        what = f"switched to {target.name}" if target is not None else "On"
        return Entered(Stage.SHORT, target, f"GCS Short Failsafe: {what}")

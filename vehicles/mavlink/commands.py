"""COMMAND_LONG and COMMAND_INT: what each command does and the COMMAND_ACK it earns.

Every command gets exactly one COMMAND_ACK, never silence: the result is
ACCEPTED, DENIED (a bad parameter, e.g. a point outside the area or an
unsupported frame), FAILED (refused in this state, ArduPilot's usual answer)
or UNSUPPORTED (a command this vehicle does not know). Messages a command asks
for (REQUEST_MESSAGE, ...) follow the ACK.

Both encodings are accepted for every command; a location comes in COMMAND_INT
as x/y degE7 with a frame, in COMMAND_LONG as param5/param6 degrees (relative
altitude), as ArduPilot converts it.

Parameters are floats on the wire and may be NaN, infinite or absurd: a
parameter used as a number (a mode, a message id, an item index, an interval)
is checked with `whole` first, and one that is not a finite number in range
gets DENIED, never an exception.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from protocol import codec
from protocol.ardupilot import PlaneMode
from protocol.codec import MavlinkMessage
from protocol.geo import deg_to_e7
from vehicles.mavlink.autopilot import (
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_FAILED,
    MAV_RESULT_UNSUPPORTED,
    Autopilot,
)
from vehicles.mavlink.lockstep import LockstepPlanner
from vehicles.mavlink.telemetry import AUTOPILOT_VERSION, HOME_POSITION, StreamSchedule

MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_FLIGHTTERMINATION = 185
MAV_CMD_DO_REPOSITION = 192
MAV_CMD_DO_SET_MISSION_CURRENT = 224
MAV_CMD_MISSION_START = 300
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_GET_HOME_POSITION = 410
MAV_CMD_GET_MESSAGE_INTERVAL = 510
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_DO_REPOSITION_FLAGS_CHANGE_MODE = 1

AMSL_FRAMES = frozenset({0, 5})
"""MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT: altitude above mean sea level."""
RELATIVE_FRAMES = frozenset({3, 6, 10, 11})
"""GLOBAL_RELATIVE_ALT(_INT) and GLOBAL_TERRAIN_ALT(_INT): the terrain is flat here."""
MIN_INTERVAL_US = 20_000
"""SET_MESSAGE_INTERVAL: at most 50 Hz per message, as the SR0_* stream rates."""
MAX_INTERVAL_US = 2**31 - 1
"""MESSAGE_INTERVAL.interval_us is an int32."""


def whole(value: float, low: int, high: int) -> int | None:
    """A float parameter as the integer it stands for (truncated, as C casts it), or None
    when it is NaN, infinite or outside ``low..high``."""
    if not math.isfinite(value) or not low <= value < high + 1:
        return None
    return int(value)


@dataclass(frozen=True, kw_only=True, slots=True)
class CommandRequest:
    """A COMMAND_LONG or COMMAND_INT in one form."""

    command: int
    """MAV_CMD."""
    params: tuple[float, float, float, float]
    """param1..param4."""
    lat_e7: int | None
    """Latitude, degE7 (COMMAND_INT x, or COMMAND_LONG param5 converted)."""
    lon_e7: int | None
    """Longitude, degE7 (COMMAND_INT y, or COMMAND_LONG param6 converted)."""
    z: float
    """param7 / z: an altitude for the location commands."""
    frame: int
    """MAV_FRAME of the location (relative altitude for COMMAND_LONG)."""
    source: tuple[int, int]
    """(system, component) that sent it: the ACK goes there."""

    @classmethod
    def from_message(cls, msg: MavlinkMessage) -> CommandRequest:
        """The request in a parsed COMMAND_LONG or COMMAND_INT."""
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        params = (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4))
        if msg.get_type() == "COMMAND_INT":
            return cls(
                command=msg.command,
                params=params,
                lat_e7=int(msg.x),
                lon_e7=int(msg.y),
                z=float(msg.z),
                frame=int(msg.frame),
                source=source,
            )
        lat, lon = float(msg.param5), float(msg.param6)
        finite = math.isfinite(lat) and math.isfinite(lon)
        return cls(
            command=msg.command,
            params=params,
            lat_e7=deg_to_e7(lat) if finite else None,
            lon_e7=deg_to_e7(lon) if finite else None,
            z=float(msg.param7),
            frame=3,
            source=source,
        )


class CommandContext(Protocol):
    """What the commands act on (the `Vehicle`)."""

    autopilot: Autopilot
    lockstep: LockstepPlanner
    schedule: StreamSchedule
    sysid: int

    @property
    def sim_s(self) -> float: ...
    @property
    def now_s(self) -> float: ...
    @property
    def message_ids(self) -> frozenset[int]: ...
    def build_message(self, msg_id: int) -> MavlinkMessage | None: ...


@dataclass(slots=True)
class Outcome:
    """A command's result and the messages to send after its ACK."""

    result: int
    after: list[MavlinkMessage] = field(default_factory=list)


Handler = Callable[[CommandContext, CommandRequest], Outcome]


def handle(ctx: CommandContext, request: CommandRequest) -> list[MavlinkMessage]:
    """The COMMAND_ACK for ``request``, then whatever it asked for."""
    handler = HANDLERS.get(request.command)
    outcome = Outcome(MAV_RESULT_UNSUPPORTED) if handler is None else handler(ctx, request)
    ack = codec.message(
        "command_ack",
        command=request.command,
        result=outcome.result,
        progress=0,
        result_param2=0,
        target_system=request.source[0],
        target_component=request.source[1],
    )
    return [ack, *outcome.after]


def _arm_disarm(ctx: CommandContext, r: CommandRequest) -> Outcome:
    return Outcome(ctx.autopilot.arm_disarm(r.params[0], r.params[1], ctx.sim_s))


def _set_mode(ctx: CommandContext, r: CommandRequest) -> Outcome:
    base, custom = whole(r.params[0], 0, 255), whole(r.params[1], 0, 2**32 - 1)
    if base is None or custom is None:
        return Outcome(MAV_RESULT_DENIED)
    if not base & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return Outcome(MAV_RESULT_DENIED)  # only custom (ArduPilot) modes have a meaning
    return Outcome(ctx.autopilot.set_mode(custom, ctx.sim_s))


def _takeoff(ctx: CommandContext, r: CommandRequest) -> Outcome:
    return Outcome(ctx.autopilot.takeoff(r.z, ctx.sim_s))


def location(
    autopilot: Autopilot,
    lat_e7: int | None,
    lon_e7: int | None,
    z: float,
    frame: int,
    *,
    clamp: bool = False,
) -> tuple[tuple[int, int], float | None] | None:
    """The cell of a commanded point and its altitude above home, or None if unusable.

    Unusable: no position, an unsupported frame, or a point outside the area
    (the airframe may not leave it, constraint C_b); with ``clamp`` a point
    outside is the nearest cell of the area instead.
    """
    if lat_e7 is None or lon_e7 is None:
        return None
    if frame in AMSL_FRAMES:
        alt_m: float | None = z - autopilot.scenario.origin.alt_m
    elif frame in RELATIVE_FRAMES:
        alt_m = z
    else:
        return None
    cell, inside = autopilot.cell_of_e7(lat_e7, lon_e7)
    if not inside and not clamp:
        return None
    return cell, alt_m if alt_m is not None and math.isfinite(alt_m) and alt_m > 0 else None


def item_latlon_e7(msg: MavlinkMessage) -> tuple[int | None, int | None]:
    """A MISSION_ITEM(_INT)'s x/y as degE7 (None where a float one is not a finite latitude
    or longitude)."""
    if msg.get_type() == "MISSION_ITEM_INT":
        return int(msg.x), int(msg.y)
    lat, lon = float(msg.x), float(msg.y)
    if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180):
        return None, None
    return round(lat * 1e7), round(lon * 1e7)


def _reposition(ctx: CommandContext, r: CommandRequest) -> Outcome:
    # ArduPlane flies to any point (its fence, if enabled, may DENY it); the grid
    # airframe cannot leave the area, so a point beyond it is its nearest cell
    target = location(ctx.autopilot, r.lat_e7, r.lon_e7, r.z, r.frame, clamp=True)
    if target is None:
        return Outcome(MAV_RESULT_DENIED)
    cell, alt_m = target
    assert r.lat_e7 is not None and r.lon_e7 is not None
    inside = ctx.autopilot.cell_of_e7(r.lat_e7, r.lon_e7)[1]
    flags = whole(r.params[1], 0, 2**32 - 1)
    if flags is None:
        return Outcome(MAV_RESULT_DENIED)
    change_mode = bool(flags & MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)
    result = ctx.autopilot.reposition(cell, alt_m, change_mode=change_mode, sim_s=ctx.sim_s)
    if result == MAV_RESULT_ACCEPTED and inside:
        ctx.lockstep.assign(ctx.sysid, cell)  # the CS assignment: eq. (14) to its centre
    return Outcome(result)


def _change_speed(ctx: CommandContext, r: CommandRequest) -> Outcome:
    speed_type = whole(r.params[0], 0, 3)
    if speed_type is None or not math.isfinite(r.params[1]):
        return Outcome(MAV_RESULT_DENIED)
    return Outcome(ctx.autopilot.change_speed(speed_type, r.params[1]))


def _request_message(ctx: CommandContext, r: CommandRequest) -> Outcome:
    msg_id = whole(r.params[0], 0, 2**24 - 1)
    if msg_id is None:
        return Outcome(MAV_RESULT_DENIED)
    msg = ctx.build_message(msg_id)
    if msg is None:
        return Outcome(MAV_RESULT_FAILED)
    return Outcome(MAV_RESULT_ACCEPTED, [msg])


def _request_capabilities(ctx: CommandContext, r: CommandRequest) -> Outcome:
    if r.params[0] != 1.0:
        return Outcome(MAV_RESULT_ACCEPTED)  # param1 0: nothing asked for
    msg = ctx.build_message(AUTOPILOT_VERSION)
    assert msg is not None
    return Outcome(MAV_RESULT_ACCEPTED, [msg])


def _home_position(ctx: CommandContext, r: CommandRequest) -> Outcome:
    msg = ctx.build_message(HOME_POSITION)
    assert msg is not None
    return Outcome(MAV_RESULT_ACCEPTED, [msg])


def _set_message_interval(ctx: CommandContext, r: CommandRequest) -> Outcome:
    msg_id, interval_us = whole(r.params[0], 0, 2**24 - 1), r.params[1]
    if msg_id is None:
        return Outcome(MAV_RESULT_DENIED)
    if msg_id not in ctx.message_ids:
        return Outcome(MAV_RESULT_DENIED)  # ArduPilot: a message it cannot send
    if not math.isfinite(interval_us) or interval_us < -1 or interval_us > MAX_INTERVAL_US:
        return Outcome(MAV_RESULT_DENIED)
    if 0 < interval_us < MIN_INTERVAL_US:
        return Outcome(MAV_RESULT_DENIED)
    ctx.schedule.set_interval_us(msg_id, interval_us, ctx.now_s)
    return Outcome(MAV_RESULT_ACCEPTED)


def _get_message_interval(ctx: CommandContext, r: CommandRequest) -> Outcome:
    msg_id = whole(r.params[0], 0, 2**24 - 1)
    if msg_id is None:
        return Outcome(MAV_RESULT_DENIED)
    if msg_id not in ctx.message_ids:
        return Outcome(MAV_RESULT_FAILED)
    reply = codec.message("message_interval", msg_id, ctx.schedule.interval_us(msg_id))
    return Outcome(MAV_RESULT_ACCEPTED, [reply])


def _flight_termination(ctx: CommandContext, r: CommandRequest) -> Outcome:
    if r.params[0] > 0.5:
        ctx.autopilot.terminate(ctx.sim_s)
        ctx.lockstep.terminate(ctx.sysid)
        return Outcome(MAV_RESULT_ACCEPTED)
    # "terminate off": fine unless it is too late
    return Outcome(MAV_RESULT_FAILED if ctx.autopilot.terminated else MAV_RESULT_ACCEPTED)


def _mode_command(mode: PlaneMode) -> Handler:
    def handler(ctx: CommandContext, r: CommandRequest) -> Outcome:
        return Outcome(ctx.autopilot.set_mode(mode, ctx.sim_s))

    return handler


def _mission_start(ctx: CommandContext, r: CommandRequest) -> Outcome:
    first = whole(r.params[0], -(2**31), 2**31 - 1)
    if first is None:
        return Outcome(MAV_RESULT_DENIED)
    if first > 0 and not ctx.autopilot.set_mission_current(first):
        return Outcome(MAV_RESULT_DENIED)
    return Outcome(ctx.autopilot.set_mode(PlaneMode.AUTO, ctx.sim_s))


def _set_mission_current(ctx: CommandContext, r: CommandRequest) -> Outcome:
    seq = whole(r.params[0], -(2**31), 2**31 - 1)
    if seq is None:
        return Outcome(MAV_RESULT_DENIED)
    ok = ctx.autopilot.set_mission_current(seq)
    return Outcome(MAV_RESULT_ACCEPTED if ok else MAV_RESULT_FAILED)


HANDLERS: dict[int, Handler] = {
    MAV_CMD_COMPONENT_ARM_DISARM: _arm_disarm,
    MAV_CMD_DO_SET_MODE: _set_mode,
    MAV_CMD_NAV_TAKEOFF: _takeoff,
    MAV_CMD_DO_REPOSITION: _reposition,
    MAV_CMD_DO_CHANGE_SPEED: _change_speed,
    MAV_CMD_REQUEST_MESSAGE: _request_message,
    MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _request_capabilities,
    MAV_CMD_GET_HOME_POSITION: _home_position,
    MAV_CMD_SET_MESSAGE_INTERVAL: _set_message_interval,
    MAV_CMD_GET_MESSAGE_INTERVAL: _get_message_interval,
    MAV_CMD_DO_FLIGHTTERMINATION: _flight_termination,
    MAV_CMD_NAV_RETURN_TO_LAUNCH: _mode_command(PlaneMode.RTL),
    MAV_CMD_NAV_LOITER_UNLIM: _mode_command(PlaneMode.LOITER),
    MAV_CMD_MISSION_START: _mission_start,
    MAV_CMD_DO_SET_MISSION_CURRENT: _set_mission_current,
}
"""The commands this vehicle knows; any other is UNSUPPORTED."""

"""Typed private messages <-> pymavlink message objects and bytes.

Why explicit per-message functions rather than reflection over field names: the
typed and wire forms differ on purpose (degrees vs degE7, ``None`` vs NaN or
-1, ``alive`` vs a flags bitmask, ``heading_sector`` vs ``heading``), and a
reader should see each mapping in one screen.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from protocol import codec
from protocol.geo import deg_to_e7, e7_to_deg
from protocol.messages import (
    SWARM_STATE_UAVS,
    MissionStart,
    PlannerStatus,
    PrivateMessage,
    SwarmState,
    TargetDetection,
    TargetPrior,
    ThreatDetection,
    Tick,
)

FLAG_ALIVE = 1
"""``HLAPF_VEHICLE_FLAGS_ALIVE``."""

NO_SUBAREA = -1
"""Wire value of ``assignment_subarea`` for no assignment."""

NO_MOVE = 255
"""Wire value of ``move_tier`` when the vehicle did not move (step 0, or not alive)."""

NO_GOAL = 65535
"""Wire value of a HLAPF_SWARM_STATE goal coordinate for no goal."""
ALIVE_BIT = 8
"""HLAPF_SWARM_STATE ``state``: bit 3 alive, bits 0-2 the heading sector."""

PRIVATE_MESSAGE_IDS = range(60100, 60108)
"""Message ids of the dialect's private messages."""


def _nan_if_none(value: float | None) -> float:
    return math.nan if value is None else value


def _none_if_nan(value: float) -> float | None:
    return None if math.isnan(value) else value


def to_mavlink(message: PrivateMessage) -> codec.MavlinkMessage:
    """The generated pymavlink message object for a typed private message."""
    m = codec.mavlink_module()
    match message:
        case TargetDetection():
            return m.MAVLink_hlapf_target_detection_message(
                mission_id=message.mission_id,
                step=message.step,
                vehicle_id=message.vehicle_id,
                target_id=message.target_id,
                lat=deg_to_e7(message.lat_deg),
                lon=deg_to_e7(message.lon_deg),
            )
        case ThreatDetection():
            return m.MAVLink_hlapf_threat_detection_message(
                mission_id=message.mission_id,
                step=message.step,
                vehicle_id=message.vehicle_id,
                threat_id=message.threat_id,
                lat=message.lat_deg,
                lon=message.lon_deg,
                radius=message.radius_m,
            )
        case PlannerStatus():
            return m.MAVLink_hlapf_planner_status_message(
                mission_id=message.mission_id,
                step=message.step,
                vehicle_id=message.vehicle_id,
                cell_x=message.cell_x,
                cell_y=message.cell_y,
                heading=int(message.heading_sector),
                field_magnitude=message.field_magnitude,
                assignment_state=int(message.assignment_state),
                assignment_subarea=(
                    NO_SUBAREA if message.assignment_subarea is None else message.assignment_subarea
                ),
                detections=message.detection_count,
                threats=message.threat_count,
                flags=FLAG_ALIVE if message.alive else 0,
                move_tier=NO_MOVE if message.move_tier is None else message.move_tier,
            )
        case Tick():
            return m.MAVLink_hlapf_tick_message(
                step=message.step,
                mission_id=message.mission_id,
                states=message.state_count,
                detections=message.detection_count,
                threats=message.threat_count,
            )
        case MissionStart():
            return m.MAVLink_hlapf_mission_start_message(
                mission_id=message.mission_id,
                seed=message.seed,
                steps=message.steps,
                planner=int(message.planner),
                scenario_hash=list(message.scenario_hash),
                uav_count=message.uav_count,
                first_sysid=message.first_sysid,
                network_size=message.network_size,
            )
        case TargetPrior():
            return m.MAVLink_hlapf_target_prior_message(
                mission_id=message.mission_id,
                target_id=message.target_id,
                index=message.index,
                count=message.count,
                lat=message.lat_deg,
                lon=message.lon_deg,
                speed=_nan_if_none(message.speed_m_s),
                heading=_nan_if_none(message.heading_rad),
                value=message.value,
            )
        case SwarmState():
            pad = [0] * (SWARM_STATE_UAVS - len(message.cells))
            return m.MAVLink_hlapf_swarm_state_message(
                mission_id=message.mission_id,
                step=message.step,
                first_uav=message.first_uav,
                count=len(message.cells),
                cell_x=[x for x, _ in message.cells] + pad,
                cell_y=[y for _, y in message.cells] + pad,
                goal_x=[NO_GOAL if g is None else g[0] for g in message.goals] + pad,
                goal_y=[NO_GOAL if g is None else g[1] for g in message.goals] + pad,
                state=[
                    h | (ALIVE_BIT if a else 0)
                    for h, a in zip(message.headings, message.alive, strict=True)
                ]
                + pad,
            )
    raise TypeError(f"not a private message: {message!r}")  # pragma: no cover


def encode(message: PrivateMessage, mav: Any) -> bytes:
    """One MAVLink 2 packet for ``message``, from ``mav``'s system/component ids."""
    return codec.pack(mav, to_mavlink(message))


def _target_detection(msg: Any) -> TargetDetection:
    return TargetDetection(
        mission_id=msg.mission_id,
        step=msg.step,
        vehicle_id=msg.vehicle_id,
        target_id=msg.target_id,
        lat_deg=e7_to_deg(msg.lat),
        lon_deg=e7_to_deg(msg.lon),
    )


def _threat_detection(msg: Any) -> ThreatDetection:
    return ThreatDetection(
        mission_id=msg.mission_id,
        step=msg.step,
        vehicle_id=msg.vehicle_id,
        threat_id=msg.threat_id,
        lat_deg=msg.lat,
        lon_deg=msg.lon,
        radius_m=msg.radius,
    )


def _planner_status(msg: Any) -> PlannerStatus:
    return PlannerStatus(
        mission_id=msg.mission_id,
        step=msg.step,
        vehicle_id=msg.vehicle_id,
        cell_x=msg.cell_x,
        cell_y=msg.cell_y,
        heading_sector=msg.heading,
        field_magnitude=msg.field_magnitude,
        assignment_state=msg.assignment_state,
        assignment_subarea=None if msg.assignment_subarea < 0 else msg.assignment_subarea,
        detection_count=msg.detections,
        threat_count=msg.threats,
        alive=bool(msg.flags & FLAG_ALIVE),
        move_tier=None if msg.move_tier == NO_MOVE else msg.move_tier,
    )


def _tick(msg: Any) -> Tick:
    return Tick(
        step=msg.step,
        mission_id=msg.mission_id,
        state_count=msg.states,
        detection_count=msg.detections,
        threat_count=msg.threats,
    )


def _mission_start(msg: Any) -> MissionStart:
    return MissionStart(
        mission_id=msg.mission_id,
        seed=msg.seed,
        steps=msg.steps,
        planner=msg.planner,
        scenario_hash=bytes(msg.scenario_hash),
        uav_count=msg.uav_count,
        first_sysid=msg.first_sysid,
        network_size=msg.network_size,
    )


def _target_prior(msg: Any) -> TargetPrior:
    return TargetPrior(
        mission_id=msg.mission_id,
        target_id=msg.target_id,
        index=msg.index,
        count=msg.count,
        lat_deg=msg.lat,
        lon_deg=msg.lon,
        speed_m_s=_none_if_nan(msg.speed),
        heading_rad=_none_if_nan(msg.heading),
        value=msg.value,
    )


def _swarm_state(msg: Any) -> SwarmState:
    n = msg.count
    if not 1 <= n <= SWARM_STATE_UAVS:
        raise ValueError(f"HLAPF_SWARM_STATE.count: 1..{SWARM_STATE_UAVS}, got {n}")
    gx, gy = msg.goal_x[:n], msg.goal_y[:n]
    return SwarmState(
        mission_id=msg.mission_id,
        step=msg.step,
        first_uav=msg.first_uav,
        cells=tuple(zip(msg.cell_x[:n], msg.cell_y[:n], strict=True)),
        headings=tuple(b & 7 for b in msg.state[:n]),
        alive=tuple(bool(b & ALIVE_BIT) for b in msg.state[:n]),
        goals=tuple(
            None if x == NO_GOAL or y == NO_GOAL else (x, y) for x, y in zip(gx, gy, strict=True)
        ),
    )


_DECODERS: dict[str, Callable[[Any], PrivateMessage]] = {
    "HLAPF_TARGET_DETECTION": _target_detection,
    "HLAPF_THREAT_DETECTION": _threat_detection,
    "HLAPF_PLANNER_STATUS": _planner_status,
    "HLAPF_TICK": _tick,
    "HLAPF_MISSION_START": _mission_start,
    "HLAPF_TARGET_PRIOR": _target_prior,
    "HLAPF_SWARM_STATE": _swarm_state,
}


def from_mavlink(msg: codec.MavlinkMessage) -> PrivateMessage | None:
    """The typed form of a parsed private message, or None for any other message.

    Raises ValueError (naming the field) when a message of ours carries values
    our types refuse, e.g. an unknown assignment state from a newer peer.
    """
    decoder = _DECODERS.get(msg.get_type())
    if decoder is None:
        return None
    return decoder(msg)


def decode(data: bytes, mav: Any) -> list[PrivateMessage]:
    """Every private message in ``data`` (one or more packets), in order.

    Other messages and bad data are skipped; use ``mav.parse_buffer`` directly to
    see them. ``mav`` should be a fresh or robust codec from ``codec.make_mavlink``.
    """
    decoded: list[PrivateMessage] = []
    for msg in mav.parse_buffer(data) or []:
        typed = from_mavlink(msg)
        if typed is not None:
            decoded.append(typed)
    return decoded

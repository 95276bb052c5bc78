"""Private messages: typed -> bytes -> parse_buffer -> typed is the identity."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from protocol import codec, encoding
from protocol.messages import (
    SQUADRON_STATUS_VEHICLES,
    SWARM_STATE_UAVS,
    AssignmentState,
    MissionStart,
    Planner,
    PlannerStatus,
    PrivateMessage,
    Rejoin,
    SquadronStatus,
    SwarmState,
    TargetDetection,
    TargetPrior,
    ThreatDetection,
    Tick,
)

u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
u32 = st.integers(0, 0xFFFF_FFFF)
sysid = st.integers(1, 255)
sector = st.integers(0, 7)
# degE7-exact coordinates: these must survive the wire bit for bit
lat_deg = st.integers(-900_000_000, 900_000_000).map(lambda e7: e7 / 1e7)
lon_deg = st.integers(-1_800_000_000, 1_800_000_000).map(lambda e7: e7 / 1e7)
f64 = st.floats(allow_nan=False, allow_infinity=False)
f64_pos = st.floats(min_value=0.0, allow_nan=False, allow_infinity=False)
# doubles on the wire: any latitude/longitude survives bit for bit
lat_f64 = st.floats(-90, 90)
lon_f64 = st.floats(-180, 180)


target_detections = st.builds(
    TargetDetection,
    mission_id=u32,
    step=u32,
    vehicle_id=sysid,
    target_id=u16,
    lat_deg=lat_deg,
    lon_deg=lon_deg,
)
threat_detections = st.builds(
    ThreatDetection,
    mission_id=u32,
    step=u32,
    vehicle_id=sysid,
    threat_id=u16,
    lat_deg=lat_f64,
    lon_deg=lon_f64,
    radius_m=f64_pos,
)
planner_statuses = st.builds(
    PlannerStatus,
    mission_id=u32,
    step=u32,
    vehicle_id=sysid,
    cell_x=u16,
    cell_y=u16,
    heading_sector=sector,
    field_magnitude=f64_pos,
    assignment_state=st.sampled_from(AssignmentState),
    assignment_subarea=st.none() | st.integers(0, 0x7FFF),
    detection_count=u8,
    threat_count=u8,
    alive=st.booleans(),
    move_tier=st.none() | st.integers(0, 254),
)


def squadron_statuses(statuses: Sequence[PlannerStatus]) -> tuple[SquadronStatus, ...]:
    """`statuses` (one mission and step, each vehicle once) as HLAPF_SQUADRON_STATUS messages
    of up to `SQUADRON_STATUS_VEHICLES` vehicles each, in their order: `statuses()`'s
    inverse."""
    if not statuses:
        return ()
    first = statuses[0]
    if any((s.mission_id, s.step) != (first.mission_id, first.step) for s in statuses):
        raise ValueError("squadron_statuses: the statuses of one mission and step only")
    k = SQUADRON_STATUS_VEHICLES
    return tuple(
        SquadronStatus(
            mission_id=first.mission_id,
            step=first.step,
            vehicle_ids=tuple(s.vehicle_id for s in chunk),
            cells=tuple((s.cell_x, s.cell_y) for s in chunk),
            heading_sectors=tuple(s.heading_sector for s in chunk),
            alive=tuple(s.alive for s in chunk),
            field_magnitudes=tuple(s.field_magnitude for s in chunk),
            assignment_states=tuple(s.assignment_state for s in chunk),
            assignment_subareas=tuple(s.assignment_subarea for s in chunk),
            detection_counts=tuple(s.detection_count for s in chunk),
            threat_counts=tuple(s.threat_count for s in chunk),
            move_tiers=tuple(s.move_tier for s in chunk),
        )
        for chunk in (statuses[i : i + k] for i in range(0, len(statuses), k))
    )


squadron_statuses_of = st.tuples(u32, u32).flatmap(
    lambda mission_step: st.lists(
        planner_statuses.map(
            lambda s: PlannerStatus(
                **{**vars_of(s), "mission_id": mission_step[0], "step": mission_step[1]}
            )
        ),
        min_size=1,
        max_size=SQUADRON_STATUS_VEHICLES,
        unique_by=lambda s: s.vehicle_id,
    )
)
"""The statuses of one mission and step, each vehicle once: one squadron's."""
squadron_status_messages = squadron_statuses_of.map(lambda ss: squadron_statuses(ss)[0])


def vars_of(message: Any) -> dict[str, Any]:
    """A slotted message's fields by name."""
    return {name: getattr(message, name) for name in message.__dataclass_fields__}


ticks = st.builds(
    Tick,
    step=u32,
    mission_id=u32,
    state_count=u16,
    detection_count=u16,
    threat_count=u16,
)
mission_starts = st.integers(1, 255).flatmap(
    lambda size: st.builds(
        MissionStart,
        mission_id=u32,
        seed=st.integers(0, 2**64 - 1),
        steps=u32,
        planner=st.sampled_from(Planner),
        scenario_hash=st.binary(min_size=32, max_size=32),
        uav_count=st.integers(size, 65535),
        first_sysid=st.integers(1, 256 - size),
        network_size=st.just(size),
    )
)
target_priors = st.integers(1, 255).flatmap(
    lambda count: st.builds(
        TargetPrior,
        mission_id=u32,
        target_id=u16,
        index=st.integers(0, count - 1),
        count=st.just(count),
        lat_deg=lat_f64,
        lon_deg=lon_f64,
        speed_m_s=st.none() | f64_pos,
        heading_rad=st.none() | f64,
        value=f64,
    )
)
swarm_states = st.integers(1, SWARM_STATE_UAVS).flatmap(
    lambda n: st.builds(
        SwarmState,
        mission_id=u32,
        step=u32,
        first_uav=st.integers(0, 65536 - n),
        cells=st.lists(st.tuples(u16, u16), min_size=n, max_size=n).map(tuple),
        headings=st.lists(sector, min_size=n, max_size=n).map(tuple),
        alive=st.lists(st.booleans(), min_size=n, max_size=n).map(tuple),
        goals=st.lists(
            st.none() | st.tuples(st.integers(0, 65534), st.integers(0, 65534)),
            min_size=n,
            max_size=n,
        ).map(tuple),
    )
)
rejoins = st.integers(2, 0xFFFF_FFFF).flatmap(
    lambda step: st.builds(
        Rejoin,
        mission_id=u32,
        step=st.just(step),
        vehicle_id=sysid,
        out_step=st.integers(1, step - 1),
        cell_x=u16,
        cell_y=u16,
        heading_sector=sector,
    )
)
private_messages = st.one_of(
    target_detections,
    threat_detections,
    planner_statuses,
    ticks,
    mission_starts,
    target_priors,
    swarm_states,
    squadron_status_messages,
    rejoins,
)


def _round_trip(message: PrivateMessage) -> tuple[PrivateMessage, Any]:
    data = encoding.encode(message, codec.make_mavlink(7, 1))
    parsed = codec.make_mavlink(255, 190).parse_buffer(data)
    assert parsed is not None and len(parsed) == 1
    decoded = encoding.from_mavlink(parsed[0])
    assert decoded is not None
    return decoded, parsed[0]


@given(private_messages)
def test_round_trip_is_identity(message: PrivateMessage) -> None:
    decoded, raw = _round_trip(message)
    assert decoded == message
    assert type(decoded) is type(message)
    assert raw.get_srcSystem() == 7
    assert raw.get_msgId() in encoding.PRIVATE_MESSAGE_IDS


@given(lat=st.floats(-90, 90), lon=st.floats(-180, 180))
def test_detection_positions_survive_within_deg_e7(lat: float, lon: float) -> None:
    message = TargetDetection(
        mission_id=1, step=1, vehicle_id=3, target_id=2, lat_deg=lat, lon_deg=lon
    )
    decoded, _ = _round_trip(message)
    assert isinstance(decoded, TargetDetection)
    assert abs(decoded.lat_deg - lat) <= 0.5e-7 + 1e-12
    assert abs(decoded.lon_deg - lon) <= 0.5e-7 + 1e-12
    # a second trip changes nothing: the wire form is a fixed point
    again, _ = _round_trip(decoded)
    assert again == decoded


@given(lat=lat_f64, lon=lon_f64, radius=f64_pos)
def test_threat_centre_and_radius_survive_bit_for_bit(
    lat: float, lon: float, radius: float
) -> None:
    """Threats enter the planners' knowledge: the receiver must hold the sender's floats."""
    message = ThreatDetection(
        mission_id=1, step=1, vehicle_id=3, threat_id=2, lat_deg=lat, lon_deg=lon, radius_m=radius
    )
    decoded, raw = _round_trip(message)
    assert isinstance(decoded, ThreatDetection)
    assert (decoded.lat_deg, decoded.lon_deg, decoded.radius_m) == (lat, lon, radius)
    assert (raw.lat, raw.lon) == (lat, lon)


def test_unknown_prior_fields_are_nan_on_the_wire() -> None:
    prior = TargetPrior(
        mission_id=1,
        target_id=4,
        index=0,
        count=1,
        lat_deg=30.123456789012345,
        lon_deg=120.0,
        speed_m_s=None,
        heading_rad=None,
        value=1.0,
    )
    decoded, raw = _round_trip(prior)
    assert math.isnan(raw.speed) and math.isnan(raw.heading)
    assert decoded == prior
    assert raw.lat == 30.123456789012345  # double on the wire, not degE7


def test_planner_status_wire_form() -> None:
    status = PlannerStatus(
        mission_id=3,
        step=12,
        vehicle_id=5,
        cell_x=40,
        cell_y=41,
        heading_sector=3,
        field_magnitude=2.5,
        assignment_state=AssignmentState.NONE,
        assignment_subarea=None,
        detection_count=2,
        threat_count=1,
        alive=True,
        move_tier=None,
    )
    _, raw = _round_trip(status)
    assert raw.assignment_subarea == -1
    assert raw.flags == encoding.FLAG_ALIVE
    assert raw.heading == 3 and raw.detections == 2 and raw.threats == 1
    assert raw.move_tier == encoding.NO_MOVE == 255
    assert raw.mission_id == 3


def test_field_magnitude_is_a_double_on_the_wire() -> None:
    """The CS priority (eq. 13) reads it: a float32 rounding could change an assignment."""
    magnitude = 1.0 / 3.0
    status = PlannerStatus(
        mission_id=3,
        step=1,
        vehicle_id=5,
        cell_x=0,
        cell_y=0,
        heading_sector=0,
        field_magnitude=magnitude,
        assignment_state=AssignmentState.ACTIVE,
        assignment_subarea=None,
        detection_count=0,
        threat_count=0,
        alive=True,
        move_tier=2,
    )
    decoded, raw = _round_trip(status)
    assert isinstance(decoded, PlannerStatus)
    assert decoded.field_magnitude == magnitude == raw.field_magnitude
    assert decoded.move_tier == 2


def test_tick_carries_the_relay_counts() -> None:
    tick = Tick(step=4, mission_id=9, state_count=10, detection_count=2, threat_count=1)
    _, raw = _round_trip(tick)
    assert (raw.states, raw.detections, raw.threats) == (10, 2, 1)


def test_standard_messages_are_not_ours() -> None:
    m = codec.mavlink_module()
    assert encoding.from_mavlink(m.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)) is None


def test_decode_skips_other_messages_and_garbage() -> None:
    m = codec.mavlink_module()
    tx = codec.make_mavlink(9, 1)
    tick = Tick(step=3, mission_id=4, state_count=0, detection_count=0, threat_count=0)
    data = (
        codec.pack(tx, m.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3))
        + b"\x01\x02garbage"
        + encoding.encode(tick, tx)
    )
    assert encoding.decode(data, codec.make_mavlink(1, 1)) == [tick]


def test_out_of_range_wire_value_names_the_field() -> None:
    m = codec.mavlink_module()
    raw = m.MAVLink_hlapf_planner_status_message(7, 1, 2, 3, 4, 5, 1.0, 9, -1, 0, 0, 1, 255)
    with pytest.raises(ValueError, match="assignment_state"):
        encoding.from_mavlink(raw)


@given(squadron_statuses_of)
def test_a_squadron_status_carries_each_vehicles_status_unchanged(
    statuses: list[PlannerStatus],
) -> None:
    (message,) = squadron_statuses(statuses)
    decoded, raw = _round_trip(message)
    assert isinstance(decoded, SquadronStatus)
    assert decoded.statuses() == tuple(statuses)
    assert raw.count == len(statuses)

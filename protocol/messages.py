"""Typed forms of the HL-APF private messages (dialect ids 60100..60105, 60107, 60108 and 60110).

Why dataclasses over pymavlink's message objects: pymavlink's fields are wire
units without names for them (``lat`` in degE7, ``heading`` a sector,
``assignment_subarea`` -1 for none). Here every field says its unit or kind,
optional values are ``None`` rather than a sentinel, and ``__post_init__``
validates against the wire type so a bad value fails where it was made, with the
field's name. ``protocol.encoding`` converts to and from the wire.

Each message is one field table (``protocol.table``): a field is declared once,
with its wire type, unit, range and wire name (``wire(KIND, "wire_name")``),
and its checks, encoding and decoding all follow from that row. A class's
``_check`` holds only what relates two fields.

Precision follows what the value is for. Positions that enter the planners'
knowledge (threat centres and radii, priors) travel as doubles, so a receiver
converts them to kilometres and rounds them (``scenarios.grid.quantize_km``) to
the very float the simulator holds. Records (target detections) travel as degE7
(about 1 cm), like GLOBAL_POSITION_INT. The field magnitude is a double too: it
enters the cloud server's priority (eq. 13), which must equal the simulator's.

Every message of a lockstep mission carries its ``mission_id``: a late packet of
an earlier run must not enter this one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from protocol import checks
from protocol.heading import HeadingSector
from protocol.networks import MAX_VEHICLE_SYSID, SwarmLayout
from protocol.states import AssignmentState, Planner
from protocol.table import (
    Degrees,
    Digest,
    Double,
    Flag,
    IntRange,
    OrNone,
    Pair,
    UInt,
    enum_kind,
    message_fields,
    private_message,
    wire,
)

__all__ = [
    "AssignmentState",
    "MissionStart",
    "Planner",
    "PlannerStatus",
    "PrivateMessage",
    "Rejoin",
    "SquadronStatus",
    "SwarmState",
    "TargetDetection",
    "TargetPrior",
    "ThreatDetection",
    "Tick",
    "VehicleReport",
]

FLAG_ALIVE = 1
"""``HLAPF_VEHICLE_FLAGS_ALIVE``."""
NO_SUBAREA = -1
"""Wire value of ``assignment_subarea`` for no assignment."""
NO_MOVE = 255
"""Wire value of ``move_tier`` when the vehicle did not move (step 0, or not alive)."""
NO_GOAL = 65535
"""Wire value of a HLAPF_SWARM_STATE goal coordinate for no goal."""
SECTOR_BITS = 0b0111
"""HLAPF_SWARM_STATE ``state``: bits 0-2 the heading sector."""
ALIVE_BIT = 0b1000
"""HLAPF_SWARM_STATE ``state``: bit 3 alive."""
SWARM_STATE_UAVS = 24
"""UAVs per HLAPF_SWARM_STATE (its arrays' length)."""
SQUADRON_STATUS_VEHICLES = 12
"""Vehicles per HLAPF_SQUADRON_STATUS (its arrays' length: 249 bytes of MAVLink's 255)."""

# The kinds the tables share.
U8, U16, U32, U64 = UInt(8), UInt(16), UInt(32), UInt(64)
VEHICLE_ID = IntRange(1, 255)
"""A vehicle's system id (0 is MAVLink's broadcast, never a vehicle's own)."""
SECTOR = IntRange(0, 7, enum=HeadingSector)
"""A grid heading, 0..7 counter-clockwise from east (``HLAPF_HEADING_SECTOR``)."""
LAT_E7, LON_E7 = Degrees("lat", e7=True), Degrees("lon", e7=True)
LAT_DEG, LON_DEG = Degrees("lat", e7=False), Degrees("lon", e7=False)
UNKNOWN = math.nan
"""The wire's "unknown" of a double."""


@message_fields
class VehicleReport:
    """The rows a vehicle's report of a step begins with (detections and its status)."""

    mission_id: int = wire(U32)
    """Mission this report belongs to (uint32)."""
    step: int = wire(U32)
    """Step the report is of: the target was seen, the threat sensed, the status reached."""
    vehicle_id: int = wire(VEHICLE_ID)
    """System id of the reporting vehicle (1..255)."""


@private_message(60100, "HLAPF_TARGET_DETECTION")
class TargetDetection(VehicleReport):
    """HLAPF_TARGET_DETECTION: a vehicle saw a target in a step."""

    target_id: int = wire(U16)
    """Target index in the scenario (uint16)."""
    lat_deg: float = wire(LAT_E7, "lat")
    """WGS84 latitude of the target where it was seen (degE7 on the wire)."""
    lon_deg: float = wire(LON_E7, "lon")
    """WGS84 longitude of the target where it was seen (degE7 on the wire)."""


@private_message(60101, "HLAPF_THREAT_DETECTION")
class ThreatDetection(VehicleReport):
    """HLAPF_THREAT_DETECTION: a vehicle's sensor touched a threat disc in a step."""

    threat_id: int = wire(U16)
    """Threat index in the scenario (uint16)."""
    lat_deg: float = wire(LAT_DEG, "lat")
    """WGS84 latitude of the threat's centre (double on the wire)."""
    lon_deg: float = wire(LON_DEG, "lon")
    """WGS84 longitude of the threat's centre (double on the wire)."""
    radius_m: float = wire(Double(min_value=0.0, units="m"), "radius")
    """Radius of the threat disc (>= 0, double on the wire)."""


@private_message(60102, "HLAPF_PLANNER_STATUS")
class PlannerStatus(VehicleReport):
    """HLAPF_PLANNER_STATUS: the onboard planner's state after a step."""

    cell_x: int = wire(U16)
    """Grid cell index along x (east), uint16."""
    cell_y: int = wire(U16)
    """Grid cell index along y (north), uint16."""
    heading_sector: int = wire(SECTOR, "heading")
    """Grid heading, 0..7 counter-clockwise from east (see ``protocol.heading``)."""
    field_magnitude: float = wire(Double(min_value=0.0))
    """Magnitude of the potential-field force (dimensionless, >= 0), for the CS priority."""
    assignment_state: AssignmentState = wire(enum_kind(AssignmentState))
    """Assignment state."""
    assignment_subarea: int | None = wire(
        OrNone(IntRange(0, 0x7FFF, mavlink_type="int16_t"), NO_SUBAREA)
    )
    """Assigned sub-area index (0..32767), or None (-1 on the wire)."""
    detection_count: int = wire(U8, "detections")
    """How many HLAPF_TARGET_DETECTION messages this step produced (uint8)."""
    threat_count: int = wire(U8, "threats")
    """How many HLAPF_THREAT_DETECTION messages this step produced (uint8)."""
    alive: bool = wire(Flag(), "flags", bits=FLAG_ALIVE)
    """The vehicle is alive and searching (HLAPF_VEHICLE_FLAGS_ALIVE)."""
    move_tier: int | None = wire(OrNone(IntRange(0, 254), NO_MOVE))
    """Constraint tier of this step's move (0..254, 0 = best), or None: no move (255 on wire)."""


@private_message(60103, "HLAPF_TICK")
class Tick:
    """HLAPF_TICK: the ground station's lockstep clock."""

    step: int = wire(U32)
    """Step the vehicles may run now."""
    mission_id: int = wire(U32)
    """Mission this tick belongs to (uint32)."""
    state_count: int = wire(U16, "states")
    """HLAPF_SWARM_STATE relays of step ``step - 1`` the ground station sent (uint16)."""
    detection_count: int = wire(U16, "detections")
    """HLAPF_TARGET_DETECTION relays of step ``step - 1``, one per target found (uint16)."""
    threat_count: int = wire(U16, "threats")
    """HLAPF_THREAT_DETECTION relays of step ``step - 1``, one per threat sensed (uint16)."""


@private_message(60104, "HLAPF_MISSION_START")
class MissionStart:
    """HLAPF_MISSION_START: starts a search mission run."""

    mission_id: int = wire(U32)
    """Identifier of this run (uint32), echoed by ticks and priors."""
    seed: int = wire(U64)
    """Root seed of the run (uint64)."""
    steps: int = wire(U32)
    """Number of steps of the mission (uint32)."""
    planner: Planner = wire(enum_kind(Planner))
    """Planner to run."""
    scenario_hash: bytes = wire(Digest(32))
    """SHA-256 digest (32 bytes) of the canonical scenario."""
    uav_count: int = wire(IntRange(1, 65535, mavlink_type="uint16_t"))
    """Number of UAVs in the swarm, across every network (1..65535)."""
    first_sysid: int = wire(IntRange(1, 255))
    """System id of every network's first vehicle; the others follow consecutively."""
    network_size: int | None = wire(IntRange(1, 255), default=None)
    """UAVs per MAVLink network (1..254); None: `uav_count`, one network."""

    def _check(self) -> None:
        p = type(self).__name__
        size = self.network_size
        if size is None:
            size = checks.check_range(f"{p}.network_size", self.uav_count, 1, 255)
            object.__setattr__(self, "network_size", size)
        if self.first_sysid + min(size, self.uav_count) - 1 > 255:
            raise ValueError(
                f"{p}.first_sysid: {self.first_sysid} + network_size {size} - 1 "
                "exceeds system id 255"
            )

    @property
    def layout(self) -> SwarmLayout:
        """Which network and system id each UAV of the mission has."""
        assert self.network_size is not None
        return SwarmLayout(
            uav_count=self.uav_count,
            first_sysid=min(self.first_sysid, MAX_VEHICLE_SYSID),
            network_size=min(self.network_size, MAX_VEHICLE_SYSID),
        )

    @property
    def sysids(self) -> range:
        """System ids of the vehicles of network 0 (of the only network, mostly)."""
        assert self.network_size is not None
        return range(self.first_sysid, self.first_sysid + min(self.network_size, self.uav_count))


@private_message(60105, "HLAPF_TARGET_PRIOR")
class TargetPrior:
    """HLAPF_TARGET_PRIOR: what the swarm is told about one target before the search."""

    mission_id: int = wire(U32)
    """Mission this prior belongs to."""
    target_id: int = wire(U16)
    """Target index in the scenario (uint16)."""
    index: int = wire(U8)
    """Index of this prior in the set, 0..count-1."""
    count: int = wire(IntRange(1, 255))
    """Number of priors in the set (1..255)."""
    lat_deg: float = wire(LAT_DEG, "lat")
    """WGS84 latitude of the target's known start position (double on the wire)."""
    lon_deg: float = wire(LON_DEG, "lon")
    """WGS84 longitude of the target's known start position (double on the wire)."""
    speed_m_s: float | None = wire(OrNone(Double(min_value=0.0, units="m/s"), UNKNOWN), "speed")
    """Known ground speed (>= 0), or None when unknown (NaN on the wire); double."""
    heading_rad: float | None = wire(OrNone(Double(units="rad"), UNKNOWN), "heading")
    """Known heading, counter-clockwise from east, or None when unknown (NaN); double."""
    value: float = wire(Double())
    """Value of the target (weight in the targets-found metric); double."""

    def _check(self) -> None:
        checks.check_range(f"{type(self).__name__}.index", self.index, 0, self.count - 1)


@private_message(60107, "HLAPF_SWARM_STATE", count="count", length=SWARM_STATE_UAVS)
class SwarmState:
    """HLAPF_SWARM_STATE: the grid state of UAVs `first_uav` .. after a step, relayed to all.

    Up to `SWARM_STATE_UAVS` consecutive UAVs per message; each field is a
    tuple with one entry per UAV.
    """

    mission_id: int = wire(U32)
    """Mission this relay belongs to (uint32)."""
    step: int = wire(U32)
    """Step this state belongs to."""
    first_uav: int = wire(U16)
    """Swarm index of the UAV of entry 0 (uint16)."""
    cells: tuple[tuple[int, int], ...] = wire(Pair(U16), ("cell_x", "cell_y"), per_uav=True)
    """Grid cell (x, y) of each UAV, uint16 each."""
    headings: tuple[int, ...] = wire(IntRange(0, 7), "state", bits=SECTOR_BITS, per_uav=True)
    """Grid heading of each UAV, 0..7 counter-clockwise from east."""
    alive: tuple[bool, ...] = wire(Flag(), "state", bits=ALIVE_BIT, per_uav=True)
    """Each UAV is alive and searching."""
    goals: tuple[tuple[int, int] | None, ...] = wire(
        OrNone(Pair(IntRange(0, 65534, mavlink_type="uint16_t")), (NO_GOAL, NO_GOAL)),
        ("goal_x", "goal_y"),
        per_uav=True,
    )
    """Each UAV's cloud-server goal cell for the next step (0..65534 each), None for none."""

    def _check(self) -> None:
        p = type(self).__name__
        n = len(self.cells)
        if not 1 <= n <= SWARM_STATE_UAVS:
            raise ValueError(f"{p}.cells: 1..{SWARM_STATE_UAVS} UAVs per message, got {n}")
        for name in ("headings", "alive", "goals"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{p}.{name}: {len(getattr(self, name))} entries for {n} cells")
        if self.first_uav + n > 65536:
            raise ValueError(
                f"{p}.first_uav: UAVs {self.first_uav}..{self.first_uav + n - 1} exceed 65535"
            )

    @property
    def uavs(self) -> range:
        """The swarm indices this message describes."""
        return range(self.first_uav, self.first_uav + len(self.cells))


def swarm_states(
    *,
    mission_id: int,
    step: int,
    cells: Sequence[tuple[int, int]],
    headings: Sequence[int],
    alive: Sequence[bool],
    goals: Sequence[tuple[int, int] | None],
) -> tuple[SwarmState, ...]:
    """The whole swarm's state (one entry per UAV, UAV 0 first) as HLAPF_SWARM_STATE messages
    of `SWARM_STATE_UAVS` consecutive UAVs each."""
    k = SWARM_STATE_UAVS
    return tuple(
        SwarmState(
            mission_id=mission_id,
            step=step,
            first_uav=first,
            cells=tuple(cells[first : first + k]),
            headings=tuple(headings[first : first + k]),
            alive=tuple(alive[first : first + k]),
            goals=tuple(goals[first : first + k]),
        )
        for first in range(0, len(cells), k)
    )


@private_message(60108, "HLAPF_SQUADRON_STATUS", count="count", length=SQUADRON_STATUS_VEHICLES)
class SquadronStatus:
    """HLAPF_SQUADRON_STATUS: the `PlannerStatus` of up to `SQUADRON_STATUS_VEHICLES`
    vehicles of one endpoint after a step, one message for all of them.

    Each field is a tuple with one entry per vehicle, the vehicle of entry i
    being `vehicle_ids[i]`; `statuses` gives them back one `PlannerStatus`
    each. Their detections are still their own messages.
    """

    mission_id: int = wire(U32)
    """Mission this status belongs to (uint32)."""
    step: int = wire(U32)
    """Step the statuses are of."""
    vehicle_ids: tuple[int, ...] = wire(VEHICLE_ID, "vehicle_id", per_uav=True)
    """System id of each reporting vehicle (1..255), none twice."""
    cells: tuple[tuple[int, int], ...] = wire(Pair(U16), ("cell_x", "cell_y"), per_uav=True)
    """Grid cell (x, y) of each vehicle, uint16 each."""
    heading_sectors: tuple[int, ...] = wire(SECTOR, "state", bits=SECTOR_BITS, per_uav=True)
    """Grid heading of each vehicle, 0..7 counter-clockwise from east."""
    alive: tuple[bool, ...] = wire(Flag(), "state", bits=ALIVE_BIT, per_uav=True)
    """Each vehicle is alive and searching."""
    field_magnitudes: tuple[float, ...] = wire(
        Double(min_value=0.0), "field_magnitude", per_uav=True
    )
    """Magnitude of each vehicle's potential-field force (dimensionless, >= 0)."""
    assignment_states: tuple[AssignmentState, ...] = wire(
        enum_kind(AssignmentState), "assignment_state", per_uav=True
    )
    """Each vehicle's assignment state."""
    assignment_subareas: tuple[int | None, ...] = wire(
        OrNone(IntRange(0, 0x7FFF, mavlink_type="int16_t"), NO_SUBAREA),
        "assignment_subarea",
        per_uav=True,
    )
    """Each vehicle's assigned sub-area index (0..32767), or None (-1 on the wire)."""
    detection_counts: tuple[int, ...] = wire(U8, "detections", per_uav=True)
    """How many HLAPF_TARGET_DETECTION messages each vehicle produced this step."""
    threat_counts: tuple[int, ...] = wire(U8, "threats", per_uav=True)
    """How many HLAPF_THREAT_DETECTION messages each vehicle produced this step."""
    move_tiers: tuple[int | None, ...] = wire(
        OrNone(IntRange(0, 254), NO_MOVE), "move_tier", per_uav=True
    )
    """Each vehicle's move's constraint tier (0..254), or None: no move (255 on the wire)."""

    def _check(self) -> None:
        p = type(self).__name__
        n = len(self.vehicle_ids)
        if not 1 <= n <= SQUADRON_STATUS_VEHICLES:
            raise ValueError(
                f"{p}.vehicle_ids: 1..{SQUADRON_STATUS_VEHICLES} vehicles per message, got {n}"
            )
        if len(set(self.vehicle_ids)) != n:
            raise ValueError(f"{p}.vehicle_ids: a vehicle twice in {self.vehicle_ids}")
        for name in _SQUADRON_COLUMNS:
            if len(getattr(self, name)) != n:
                raise ValueError(f"{p}.{name}: {len(getattr(self, name))} entries for {n} vehicles")

    def statuses(self) -> tuple[PlannerStatus, ...]:
        """The vehicles' statuses, one `PlannerStatus` each, in entry order."""
        return tuple(
            PlannerStatus(
                mission_id=self.mission_id,
                step=self.step,
                vehicle_id=self.vehicle_ids[i],
                cell_x=self.cells[i][0],
                cell_y=self.cells[i][1],
                heading_sector=self.heading_sectors[i],
                field_magnitude=self.field_magnitudes[i],
                assignment_state=self.assignment_states[i],
                assignment_subarea=self.assignment_subareas[i],
                detection_count=self.detection_counts[i],
                threat_count=self.threat_counts[i],
                alive=self.alive[i],
                move_tier=self.move_tiers[i],
            )
            for i in range(len(self.vehicle_ids))
        )


_SQUADRON_COLUMNS = (
    "cells",
    "heading_sectors",
    "alive",
    "field_magnitudes",
    "assignment_states",
    "assignment_subareas",
    "detection_counts",
    "threat_counts",
    "move_tiers",
)
"""`SquadronStatus`'s per-vehicle fields besides `vehicle_ids`."""


@private_message(60110, "HLAPF_REJOIN")
class Rejoin:
    """HLAPF_REJOIN: a vehicle that was out of the mission is in again from `step`."""

    mission_id: int = wire(U32)
    """Mission this belongs to (uint32)."""
    step: int = wire(U32)
    """The step the vehicle runs again, with the others (uint32)."""
    vehicle_id: int = wire(VEHICLE_ID)
    """System id of the vehicle re-admitted (1..255)."""
    out_step: int = wire(U32)
    """The first step it was out of (1..step-1); the resent relays start at `out_step - 1`."""
    cell_x: int = wire(U16)
    """Grid cell along x where the ground station recorded it while it was out (uint16)."""
    cell_y: int = wire(U16)
    """Grid cell along y of that cell (uint16)."""
    heading_sector: int = wire(SECTOR, "heading")
    """Grid heading recorded with that cell, 0..7."""

    def _check(self) -> None:
        checks.check_range(f"{type(self).__name__}.out_step", self.out_step, 1, self.step - 1)


PrivateMessage = (
    TargetDetection
    | ThreatDetection
    | PlannerStatus
    | Tick
    | MissionStart
    | TargetPrior
    | SwarmState
    | SquadronStatus
    | Rejoin
)
"""Any of the dialect's private messages."""

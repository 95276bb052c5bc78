"""Typed forms of the HL-APF private messages (dialect ids 60100..60106).

Why dataclasses over pymavlink's message objects: pymavlink's fields are wire
units without names for them (``lat`` in degE7, ``heading`` a sector,
``assignment_subarea`` -1 for none). Here every field says its unit or kind,
optional values are ``None`` rather than a sentinel, and ``__post_init__``
validates against the wire type so a bad value fails where it was made, with the
field's name. ``protocol.encoding`` converts to and from the wire.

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
from dataclasses import dataclass

from protocol import checks
from protocol.heading import HeadingSector
from protocol.networks import MAX_VEHICLE_SYSID, SwarmLayout
from protocol.states import AssignmentState, Planner

__all__ = [
    "AssignmentState",
    "MissionStart",
    "Planner",
    "PlannerStatus",
    "PrivateMessage",
    "SwarmState",
    "TargetDetection",
    "TargetPrior",
    "ThreatDetection",
    "Tick",
]


def _set(obj: object, name: str, value: object) -> None:
    """Store a normalised value on a frozen dataclass (only from ``__post_init__``)."""
    object.__setattr__(obj, name, value)


def _check_vehicle_id(obj: object, prefix: str, value: int) -> None:
    # 0 is MAVLink's broadcast id, never a vehicle's own.
    _set(obj, "vehicle_id", checks.check_range(f"{prefix}.vehicle_id", value, 1, 255))


def _check_sector(obj: object, prefix: str, value: int) -> None:
    sector = checks.check_range(f"{prefix}.heading_sector", value, 0, 7)
    _set(obj, "heading_sector", HeadingSector(sector))


def _check_mission_id(obj: object, prefix: str, value: int) -> None:
    _set(obj, "mission_id", checks.check_uint(f"{prefix}.mission_id", value, 32))


def _check_double(name: str, value: float, *, min_value: float | None = None) -> float:
    """A finite double wire field (no float32 range to respect)."""
    result = checks.check_finite(name, value)
    if min_value is not None and result < min_value:
        raise ValueError(f"{name}: must be >= {min_value}, got {result}")
    return result


def _check_optional_double(
    name: str, value: float | None, *, min_value: float | None = None
) -> float | None:
    """Like ``_check_double`` but unknown is allowed: ``None``, or NaN (made ``None``)."""
    if value is None:
        return None
    try:
        if math.isnan(float(value)):
            return None
    except (TypeError, ValueError):
        pass  # check_finite reports it
    return _check_double(name, value, min_value=min_value)


@dataclass(frozen=True, kw_only=True, slots=True)
class TargetDetection:
    """HLAPF_TARGET_DETECTION: a vehicle saw a target in a step."""

    mission_id: int
    """Mission this report belongs to (uint32)."""
    step: int
    """Step in which the target was seen."""
    vehicle_id: int
    """System id of the vehicle that saw it (1..255)."""
    target_id: int
    """Target index in the scenario (uint16)."""
    lat_deg: float
    """WGS84 latitude of the target where it was seen."""
    lon_deg: float
    """WGS84 longitude of the target where it was seen."""

    def __post_init__(self) -> None:
        p = type(self).__name__
        _check_mission_id(self, p, self.mission_id)
        _set(self, "step", checks.check_uint(f"{p}.step", self.step, 32))
        _check_vehicle_id(self, p, self.vehicle_id)
        _set(self, "target_id", checks.check_uint(f"{p}.target_id", self.target_id, 16))
        _set(self, "lat_deg", checks.check_lat_deg(f"{p}.lat_deg", self.lat_deg))
        _set(self, "lon_deg", checks.check_lon_deg(f"{p}.lon_deg", self.lon_deg))


@dataclass(frozen=True, kw_only=True, slots=True)
class ThreatDetection:
    """HLAPF_THREAT_DETECTION: a vehicle's sensor touched a threat disc in a step."""

    mission_id: int
    """Mission this report belongs to (uint32)."""
    step: int
    """Step in which the threat was sensed."""
    vehicle_id: int
    """System id of the vehicle that sensed it (1..255)."""
    threat_id: int
    """Threat index in the scenario (uint16)."""
    lat_deg: float
    """WGS84 latitude of the threat's centre (double on the wire)."""
    lon_deg: float
    """WGS84 longitude of the threat's centre (double on the wire)."""
    radius_m: float
    """Radius of the threat disc (>= 0, double on the wire)."""

    def __post_init__(self) -> None:
        p = type(self).__name__
        _check_mission_id(self, p, self.mission_id)
        _set(self, "step", checks.check_uint(f"{p}.step", self.step, 32))
        _check_vehicle_id(self, p, self.vehicle_id)
        _set(self, "threat_id", checks.check_uint(f"{p}.threat_id", self.threat_id, 16))
        _set(self, "lat_deg", checks.check_lat_deg(f"{p}.lat_deg", self.lat_deg))
        _set(self, "lon_deg", checks.check_lon_deg(f"{p}.lon_deg", self.lon_deg))
        _set(self, "radius_m", _check_double(f"{p}.radius_m", self.radius_m, min_value=0.0))


@dataclass(frozen=True, kw_only=True, slots=True)
class PlannerStatus:
    """HLAPF_PLANNER_STATUS: the onboard planner's state after a step."""

    mission_id: int
    """Mission this status belongs to (uint32)."""
    step: int
    """Step this status belongs to."""
    vehicle_id: int
    """System id of the reporting vehicle (1..255)."""
    cell_x: int
    """Grid cell index along x (east), uint16."""
    cell_y: int
    """Grid cell index along y (north), uint16."""
    heading_sector: int
    """Grid heading, 0..7 counter-clockwise from east (see ``protocol.heading``)."""
    field_magnitude: float
    """Magnitude of the potential-field force (dimensionless, >= 0), for the CS priority."""
    assignment_state: AssignmentState
    """Assignment state."""
    assignment_subarea: int | None
    """Assigned sub-area index (0..32767), or None (-1 on the wire)."""
    detection_count: int
    """How many HLAPF_TARGET_DETECTION messages this step produced (uint8)."""
    threat_count: int
    """How many HLAPF_THREAT_DETECTION messages this step produced (uint8)."""
    alive: bool
    """The vehicle is alive and searching (HLAPF_VEHICLE_FLAGS_ALIVE)."""
    move_tier: int | None
    """Constraint tier of this step's move (0..254, 0 = best), or None: no move (255 on wire)."""

    def __post_init__(self) -> None:
        p = type(self).__name__
        _check_mission_id(self, p, self.mission_id)
        _set(self, "step", checks.check_uint(f"{p}.step", self.step, 32))
        _check_vehicle_id(self, p, self.vehicle_id)
        _set(self, "cell_x", checks.check_uint(f"{p}.cell_x", self.cell_x, 16))
        _set(self, "cell_y", checks.check_uint(f"{p}.cell_y", self.cell_y, 16))
        _check_sector(self, p, self.heading_sector)
        magnitude = _check_double(f"{p}.field_magnitude", self.field_magnitude, min_value=0.0)
        _set(self, "field_magnitude", magnitude)
        state = checks.check_range(f"{p}.assignment_state", self.assignment_state, 0, 3)
        _set(self, "assignment_state", AssignmentState(state))
        if self.assignment_subarea is not None:
            subarea = checks.check_range(
                f"{p}.assignment_subarea", self.assignment_subarea, 0, 0x7FFF
            )
            _set(self, "assignment_subarea", subarea)
        _set(
            self,
            "detection_count",
            checks.check_uint(f"{p}.detection_count", self.detection_count, 8),
        )
        _set(self, "threat_count", checks.check_uint(f"{p}.threat_count", self.threat_count, 8))
        _set(self, "alive", bool(self.alive))
        if self.move_tier is not None:
            _set(self, "move_tier", checks.check_range(f"{p}.move_tier", self.move_tier, 0, 254))


@dataclass(frozen=True, kw_only=True, slots=True)
class Tick:
    """HLAPF_TICK: the ground station's lockstep clock."""

    step: int
    """Step the vehicles may run now."""
    mission_id: int
    """Mission this tick belongs to (uint32)."""
    state_count: int
    """HLAPF_SWARM_STATE relays of step ``step - 1`` the ground station sent (uint16)."""
    detection_count: int
    """HLAPF_TARGET_DETECTION relays of step ``step - 1``, one per target found (uint16)."""
    threat_count: int
    """HLAPF_THREAT_DETECTION relays of step ``step - 1``, one per threat sensed (uint16)."""

    def __post_init__(self) -> None:
        p = type(self).__name__
        _set(self, "step", checks.check_uint(f"{p}.step", self.step, 32))
        _check_mission_id(self, p, self.mission_id)
        for name in ("state_count", "detection_count", "threat_count"):
            _set(self, name, checks.check_uint(f"{p}.{name}", getattr(self, name), 16))


@dataclass(frozen=True, kw_only=True, slots=True)
class MissionStart:
    """HLAPF_MISSION_START: starts a search mission run."""

    mission_id: int
    """Identifier of this run (uint32), echoed by ticks and priors."""
    seed: int
    """Root seed of the run (uint64)."""
    steps: int
    """Number of steps of the mission (uint32)."""
    planner: Planner
    """Planner to run."""
    scenario_hash: bytes
    """SHA-256 digest (32 bytes) of the canonical scenario."""
    uav_count: int
    """Number of UAVs in the swarm, across every network (1..65535)."""
    first_sysid: int
    """System id of every network's first vehicle; the others follow consecutively."""
    network_size: int | None = None
    """UAVs per MAVLink network (1..254); None: `uav_count`, one network."""

    def __post_init__(self) -> None:
        p = type(self).__name__
        _set(self, "mission_id", checks.check_uint(f"{p}.mission_id", self.mission_id, 32))
        _set(self, "seed", checks.check_uint(f"{p}.seed", self.seed, 64))
        _set(self, "steps", checks.check_uint(f"{p}.steps", self.steps, 32))
        _set(self, "planner", Planner(checks.check_range(f"{p}.planner", self.planner, 0, 2)))
        digest = bytes(self.scenario_hash)
        if len(digest) != 32:
            raise ValueError(f"{p}.scenario_hash: must be 32 bytes (SHA-256), got {len(digest)}")
        _set(self, "scenario_hash", digest)
        count = checks.check_range(f"{p}.uav_count", self.uav_count, 1, 65535)
        _set(self, "uav_count", count)
        size = count if self.network_size is None else self.network_size
        size = checks.check_range(f"{p}.network_size", size, 1, 255)
        _set(self, "network_size", size)
        first = checks.check_range(f"{p}.first_sysid", self.first_sysid, 1, 255)
        if first + min(size, count) - 1 > 255:
            raise ValueError(
                f"{p}.first_sysid: {first} + network_size {size} - 1 exceeds system id 255"
            )
        _set(self, "first_sysid", first)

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


@dataclass(frozen=True, kw_only=True, slots=True)
class TargetPrior:
    """HLAPF_TARGET_PRIOR: what the swarm is told about one target before the search."""

    mission_id: int
    """Mission this prior belongs to."""
    target_id: int
    """Target index in the scenario (uint16)."""
    index: int
    """Index of this prior in the set, 0..count-1."""
    count: int
    """Number of priors in the set (1..255)."""
    lat_deg: float
    """WGS84 latitude of the target's known start position (double on the wire)."""
    lon_deg: float
    """WGS84 longitude of the target's known start position (double on the wire)."""
    speed_m_s: float | None
    """Known ground speed (>= 0), or None when unknown (NaN on the wire); double."""
    heading_rad: float | None
    """Known heading, counter-clockwise from east, or None when unknown (NaN); double."""
    value: float
    """Value of the target (weight in the targets-found metric); double."""

    def __post_init__(self) -> None:
        p = type(self).__name__
        _set(self, "mission_id", checks.check_uint(f"{p}.mission_id", self.mission_id, 32))
        _set(self, "target_id", checks.check_uint(f"{p}.target_id", self.target_id, 16))
        count = checks.check_range(f"{p}.count", self.count, 1, 255)
        _set(self, "count", count)
        _set(self, "index", checks.check_range(f"{p}.index", self.index, 0, count - 1))
        _set(self, "lat_deg", checks.check_lat_deg(f"{p}.lat_deg", self.lat_deg))
        _set(self, "lon_deg", checks.check_lon_deg(f"{p}.lon_deg", self.lon_deg))
        speed = _check_optional_double(f"{p}.speed_m_s", self.speed_m_s, min_value=0.0)
        _set(self, "speed_m_s", speed)
        _set(self, "heading_rad", _check_optional_double(f"{p}.heading_rad", self.heading_rad))
        _set(self, "value", _check_double(f"{p}.value", self.value))


SWARM_STATE_UAVS = 24
"""UAVs per HLAPF_SWARM_STATE (its arrays' length)."""


@dataclass(frozen=True, kw_only=True, slots=True)
class SwarmState:
    """HLAPF_SWARM_STATE: the grid state of UAVs `first_uav` .. after a step, relayed to all.

    Up to `SWARM_STATE_UAVS` consecutive UAVs per message; each field is a
    tuple with one entry per UAV.
    """

    mission_id: int
    """Mission this relay belongs to (uint32)."""
    step: int
    """Step this state belongs to."""
    first_uav: int
    """Swarm index of the UAV of entry 0 (uint16)."""
    cells: tuple[tuple[int, int], ...]
    """Grid cell (x, y) of each UAV, uint16 each."""
    headings: tuple[int, ...]
    """Grid heading of each UAV, 0..7 counter-clockwise from east."""
    alive: tuple[bool, ...]
    """Each UAV is alive and searching."""
    goals: tuple[tuple[int, int] | None, ...]
    """Each UAV's cloud-server goal cell for the next step (0..65534 each), None for none."""

    def __post_init__(self) -> None:
        p = type(self).__name__
        _check_mission_id(self, p, self.mission_id)
        _set(self, "step", checks.check_uint(f"{p}.step", self.step, 32))
        n = len(self.cells)
        if not 1 <= n <= SWARM_STATE_UAVS:
            raise ValueError(f"{p}.cells: 1..{SWARM_STATE_UAVS} UAVs per message, got {n}")
        for name in ("headings", "alive", "goals"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{p}.{name}: {len(getattr(self, name))} entries for {n} cells")
        first = checks.check_uint(f"{p}.first_uav", self.first_uav, 16)
        if first + n > 65536:
            raise ValueError(f"{p}.first_uav: UAVs {first}..{first + n - 1} exceed 65535")
        _set(self, "first_uav", first)
        cells = tuple(
            (
                checks.check_uint(f"{p}.cells[{i}][0]", int(x), 16),
                checks.check_uint(f"{p}.cells[{i}][1]", int(y), 16),
            )
            for i, (x, y) in enumerate(self.cells)
        )
        _set(self, "cells", cells)
        headings = tuple(
            checks.check_range(f"{p}.headings[{i}]", int(h), 0, 7)
            for i, h in enumerate(self.headings)
        )
        _set(self, "headings", headings)
        _set(self, "alive", tuple(bool(a) for a in self.alive))
        goals: list[tuple[int, int] | None] = []
        for i, goal in enumerate(self.goals):
            if goal is None:
                goals.append(None)
                continue
            gx = checks.check_range(f"{p}.goals[{i}][0]", int(goal[0]), 0, 65534)
            gy = checks.check_range(f"{p}.goals[{i}][1]", int(goal[1]), 0, 65534)
            goals.append((gx, gy))
        _set(self, "goals", tuple(goals))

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


PrivateMessage = (
    TargetDetection
    | ThreatDetection
    | PlannerStatus
    | Tick
    | MissionStart
    | TargetPrior
    | SwarmState
)
"""Any of the dialect's private messages."""

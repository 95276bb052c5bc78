"""What the bridge knows of the mission it publishes: identity, fleet and geography.

Payloads carry WGS84 positions beside the planner's cells and kilometres,
because a dashboard draws on a map; the conversion is `protocol.geo`'s, the
same one the MAVLink side uses, so a position published here is the one sent
to the vehicle.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from functools import cached_property

from protocol.geo import GridGeo, LatLon
from protocol.networks import SwarmLayout
from protocol.states import Planner
from scenarios.load import scenario_hash
from scenarios.model import Scenario


def grid_geo(scenario: Scenario) -> GridGeo:
    """The scenario's grid anchored at its origin (the area's south-west corner)."""
    a = scenario.area
    return GridGeo(
        origin_lat_deg=scenario.origin.lat_deg,
        origin_lon_deg=scenario.origin.lon_deg,
        origin_alt_m=scenario.origin.alt_m,
        cell_size_x_m=a.size_km_x * 1000.0 / a.cells_x,
        cell_size_y_m=a.size_km_y * 1000.0 / a.cells_y,
        n_cells_x=a.cells_x,
        n_cells_y=a.cells_y,
    )


def replay_mission_id(scenario: Scenario, planner: Planner, seed: int) -> int:
    """A uint32 mission id for an in-process run: the same arguments give the same topics.

    `gcs serve` chooses its own id (it is on the wire in HLAPF_MISSION_START);
    a simulated run has none, and a stable one lets `mosquitto_sub` filters and
    scripts be written once for a given run.
    """
    return zlib.crc32(f"{scenario_hash(scenario)}:{planner.label}:{seed}".encode())


@dataclass(frozen=True, kw_only=True)
class MissionInfo:
    """The mission being published."""

    mission_id: int
    """The mission's id (uint32, as in HLAPF_MISSION_START)."""
    scenario: Scenario
    """The resolved scenario."""
    planner: Planner
    """The planner flown (its name in the payloads: iapf, hl-apf, hapf-aco, horizon)."""
    seed: int
    """Run seed."""
    first_sysid: int = 1
    """MAVLink system id of UAV 0; UAV u is `first_sysid + u` (in each network)."""
    network_size: int | None = None
    """UAVs per MAVLink network (`protocol.networks`); a vehicle of network j > 0 is named
    by its key, 256 j + its system id."""
    _cell_latlon: dict[tuple[int, int], LatLon] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if not 0 <= self.mission_id <= 0xFFFFFFFF:
            raise ValueError(f"MissionInfo.mission_id: must be a uint32, got {self.mission_id}")
        try:
            self.layout  # noqa: B018 - checked here, used by sysid/uav
        except ValueError as exc:
            raise ValueError(f"MissionInfo: {exc}") from None

    @property
    def uav_count(self) -> int:
        """Number of UAVs."""
        return self.scenario.uavs.count

    @property
    def layout(self) -> SwarmLayout:
        """Which network and system id each UAV has."""
        return SwarmLayout(
            uav_count=self.uav_count, first_sysid=self.first_sysid, network_size=self.network_size
        )

    def sysid(self, uav: int) -> int:
        """System id (key, past one network) of UAV index `uav`."""
        return self.layout.key_of(uav)

    def uav(self, sysid: int) -> int | None:
        """UAV index of a system id (key), or None when it is not in the fleet."""
        return self.layout.uav_of_key(sysid)

    @cached_property
    def geo(self) -> GridGeo:
        """The grid in WGS84."""
        return grid_geo(self.scenario)

    @cached_property
    def scenario_hash(self) -> str:
        """`scenarios.scenario_hash` of the scenario (hex)."""
        return scenario_hash(self.scenario)

    def cell_latlon(self, cell: tuple[int, int]) -> LatLon:
        """Lat/lon of a cell's centre, cached: every step asks for the same few cells."""
        hit = self._cell_latlon.get(cell)
        if hit is None:
            hit = self.geo.cell_to_latlon(cell[0], cell[1])
            self._cell_latlon[cell] = hit
        return hit

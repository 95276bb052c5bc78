"""Grid cells <-> local metres (ENU) <-> WGS84, for one search area.

The planner thinks in grid cells and kilometres (x east, y north, from the
area's south-west corner); MAVLink speaks WGS84 latitude/longitude in degE7.
``GridGeo`` is the one place that converts, so that the ground station and
every vehicle map a position to the same cell. All geodesy is `protocol.wgs84`'s.

Frames:

- ENU: east, north, up in metres from the origin (the SW corner at
  ``origin_alt_m``), the WGS84 local tangent plane.
- Horizontal mapping (cells, km, lat/lon without altitude): the grid is laid on
  the surface at the origin's altitude. A lat/lon maps to the east/north of the
  point at that lat/lon and ``origin_alt_m``; the inverse finds the lat/lon
  whose point at ``origin_alt_m`` has the given east/north. So a vehicle's
  altitude never moves it to another cell, and a cell's lat/lon round-trips.
  (On the bare tangent plane the surface falls away: 100 km from the origin the
  plane is ~800 m above it.)

Altitudes are in the datum of ``origin_alt_m`` (`protocol.wgs84` treats it as height
above the ellipsoid; over one search area using AMSL instead shifts everything
by a near-constant geoid offset, which is harmless for the grid).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from protocol import wgs84
from scenarios.model import Scenario

DEG_E7 = 10_000_000
"""degE7 units per degree (MAVLink's integer lat/lon)."""

_SURFACE_TOLERANCE_M = 1e-6
_SURFACE_MAX_ITERATIONS = 8


def deg_to_e7(deg: float) -> int:
    """Degrees to MAVLink's int32 degE7, rounded to nearest (about 1 cm)."""
    return round(deg * DEG_E7)


def e7_to_deg(e7: int) -> float:
    """MAVLink degE7 to degrees; exact inverse of ``deg_to_e7`` on its results."""
    return e7 / DEG_E7


class Enu(NamedTuple):
    """A local position in metres from the origin."""

    east_m: float
    north_m: float
    up_m: float


class Geodetic(NamedTuple):
    """A WGS84 position."""

    lat_deg: float
    lon_deg: float
    alt_m: float


FloatArray = npt.NDArray[np.float64]


class LatLon(NamedTuple):
    """A WGS84 horizontal position."""

    lat_deg: float
    lon_deg: float


class CellLookup(NamedTuple):
    """The cell a position falls in, clamped into the grid, and whether it was inside."""

    ix: int
    iy: int
    in_bounds: bool


@dataclass(frozen=True, kw_only=True, slots=True)
class GridGeo:
    """A rectangular grid of cells anchored at its south-west corner.

    Cell (ix, iy) covers east in [ix, ix+1) * cell_size_x_m and north in
    [iy, iy+1) * cell_size_y_m; its centre is at ((ix+0.5) * cell_size_x_m,
    (iy+0.5) * cell_size_y_m).
    """

    origin_lat_deg: float
    """WGS84 latitude of the area's south-west corner."""
    origin_lon_deg: float
    """WGS84 longitude of the area's south-west corner."""
    origin_alt_m: float
    """Altitude of the origin; the grid surface lies at this altitude."""
    cell_size_x_m: float
    """Width of a cell along east."""
    cell_size_y_m: float
    """Height of a cell along north."""
    n_cells_x: int
    """Number of cells along east (fits uint16 on the wire)."""
    n_cells_y: int
    """Number of cells along north (fits uint16 on the wire)."""

    def __post_init__(self) -> None:
        if not -90.0 < self.origin_lat_deg < 90.0:
            raise ValueError(
                f"GridGeo.origin_lat_deg: must be in (-90, 90), got {self.origin_lat_deg}"
            )
        if not -180.0 <= self.origin_lon_deg <= 180.0:
            raise ValueError(
                f"GridGeo.origin_lon_deg: must be in -180..180, got {self.origin_lon_deg}"
            )
        if not math.isfinite(self.origin_alt_m):
            raise ValueError(f"GridGeo.origin_alt_m: must be finite, got {self.origin_alt_m}")
        for name in ("cell_size_x_m", "cell_size_y_m"):
            size = getattr(self, name)
            if not (math.isfinite(size) and size > 0):
                raise ValueError(f"GridGeo.{name}: must be > 0, got {size}")
        for name in ("n_cells_x", "n_cells_y"):
            count = getattr(self, name)
            if not 1 <= count <= 0xFFFF:
                raise ValueError(f"GridGeo.{name}: must be in 1..65535, got {count}")

    @property
    def width_m(self) -> float:
        """Extent of the area along east."""
        return self.n_cells_x * self.cell_size_x_m

    @property
    def height_m(self) -> float:
        """Extent of the area along north."""
        return self.n_cells_y * self.cell_size_y_m

    # --- cells <-> ENU -------------------------------------------------------------

    def cell_in_bounds(self, ix: int, iy: int) -> bool:
        """Whether (ix, iy) is a cell of the grid."""
        return 0 <= ix < self.n_cells_x and 0 <= iy < self.n_cells_y

    def cell_to_enu(self, ix: int, iy: int) -> tuple[float, float]:
        """Centre of cell (ix, iy) as (east_m, north_m); out-of-grid cells extrapolate."""
        return (ix + 0.5) * self.cell_size_x_m, (iy + 0.5) * self.cell_size_y_m

    def enu_to_cell(self, east_m: float, north_m: float) -> CellLookup:
        """The cell containing (east_m, north_m), clamped into the grid if outside it."""
        ix = math.floor(east_m / self.cell_size_x_m)
        iy = math.floor(north_m / self.cell_size_y_m)
        inside = self.cell_in_bounds(ix, iy)
        ix = min(max(ix, 0), self.n_cells_x - 1)
        iy = min(max(iy, 0), self.n_cells_y - 1)
        return CellLookup(ix, iy, inside)

    # --- ENU <-> WGS84 (3-D, the tangent plane at the origin) ----------------------

    def enu_to_geodetic(self, east_m: float, north_m: float, up_m: float) -> Geodetic:
        """A point of the ENU frame in WGS84."""
        lat, lon, alt = wgs84.enu_to_geodetic(east_m, north_m, up_m, self._origin)
        return Geodetic(lat, lon, alt)

    def geodetic_to_enu(self, lat_deg: float, lon_deg: float, alt_m: float) -> Enu:
        """A WGS84 point in the ENU frame."""
        return Enu(*wgs84.geodetic_to_enu(lat_deg, lon_deg, alt_m, self._origin))

    @property
    def _origin(self) -> wgs84.Origin:
        return self.origin_lat_deg, self.origin_lon_deg, self.origin_alt_m

    # --- horizontal: east/north on the surface <-> lat/lon -------------------------

    def latlon_to_en(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(east_m, north_m) of the point at (lat, lon) and the origin's altitude."""
        enu = self.geodetic_to_enu(lat_deg, lon_deg, self.origin_alt_m)
        return enu.east_m, enu.north_m

    def en_to_latlon(self, east_m: float, north_m: float) -> LatLon:
        """The lat/lon whose point at the origin's altitude has this east/north.

        Solves for the ENU ``up`` at which the point's altitude equals
        ``origin_alt_m``; the altitude changes with ``up`` at a rate of about
        1, so this converges in two or three steps. Remembered for the last
        `LATLON_CACHE_SIZE` points: an aircraft in lockstep waits at a cell
        centre and reports it several times a second, and the ground station
        sends cell centres as assignments (a solve is two or three conversions
        of `protocol.wgs84`).
        """
        return _en_to_latlon(self, east_m, north_m)

    def _solve_latlon(self, east_m: float, north_m: float) -> LatLon:
        up = 0.0
        point = self.enu_to_geodetic(east_m, north_m, up)
        for _ in range(_SURFACE_MAX_ITERATIONS):
            error_m = point.alt_m - self.origin_alt_m
            if abs(error_m) < _SURFACE_TOLERANCE_M:
                break
            up -= error_m
            point = self.enu_to_geodetic(east_m, north_m, up)
        return LatLon(point.lat_deg, point.lon_deg)

    # --- planner kilometres --------------------------------------------------------

    def km_to_latlon(self, x_km: float, y_km: float) -> LatLon:
        """Planner position (x east, y north, km from the SW corner) to lat/lon."""
        return self.en_to_latlon(x_km * 1000.0, y_km * 1000.0)

    def latlon_to_km(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """Lat/lon to planner position (x_km, y_km)."""
        east_m, north_m = self.latlon_to_en(lat_deg, lon_deg)
        return east_m / 1000.0, north_m / 1000.0

    def km_to_geodetic(self, x_km: float, y_km: float, alt_m: float | None = None) -> Geodetic:
        """Planner position to lat/lon/alt; ``alt_m`` defaults to the origin's altitude."""
        lat, lon = self.km_to_latlon(x_km, y_km)
        return Geodetic(lat, lon, self.origin_alt_m if alt_m is None else alt_m)

    def geodetic_to_km(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """Lat/lon (any altitude: the grid is horizontal) to planner (x_km, y_km)."""
        return self.latlon_to_km(lat_deg, lon_deg)

    def cell_to_km(self, ix: int, iy: int) -> tuple[float, float]:
        """Centre of cell (ix, iy) in planner kilometres."""
        east_m, north_m = self.cell_to_enu(ix, iy)
        return east_m / 1000.0, north_m / 1000.0

    def km_to_cell(self, x_km: float, y_km: float) -> CellLookup:
        """The cell containing planner position (x_km, y_km)."""
        return self.enu_to_cell(x_km * 1000.0, y_km * 1000.0)

    # --- cells <-> lat/lon ---------------------------------------------------------

    def cell_to_latlon(self, ix: int, iy: int) -> LatLon:
        """Lat/lon of the centre of cell (ix, iy)."""
        return self.en_to_latlon(*self.cell_to_enu(ix, iy))

    def latlon_to_cell(self, lat_deg: float, lon_deg: float) -> CellLookup:
        """The cell containing (lat, lon), clamped into the grid if outside it."""
        return self.enu_to_cell(*self.latlon_to_en(lat_deg, lon_deg))

    def cell_to_e7(self, ix: int, iy: int) -> tuple[int, int]:
        """Centre of cell (ix, iy) as MAVLink (lat, lon) in degE7 (`cell_to_latlon`, rounded
        to nearest)."""
        lat, lon = self.cell_to_latlon(ix, iy)
        return deg_to_e7(lat), deg_to_e7(lon)

    def e7_to_cell(self, lat_e7: int, lon_e7: int) -> CellLookup:
        """The cell containing a MAVLink (lat, lon) in degE7."""
        return self.latlon_to_cell(e7_to_deg(lat_e7), e7_to_deg(lon_e7))


def scenario_geo(scenario: Scenario) -> GridGeo:
    """The grid of `scenario` on the globe: SW corner at its origin, cells in metres.

    The one place both ends build it, so the ground station and the vehicles
    map cells to WGS84 identically.
    """
    area = scenario.area
    return GridGeo(
        origin_lat_deg=scenario.origin.lat_deg,
        origin_lon_deg=scenario.origin.lon_deg,
        origin_alt_m=scenario.origin.alt_m,
        cell_size_x_m=area.cell_km_x * 1000.0,
        cell_size_y_m=area.cell_km_y * 1000.0,
        n_cells_x=area.cells_x,
        n_cells_y=area.cells_y,
    )


LATLON_CACHE_SIZE = 4096
"""Surface points whose lat/lon `GridGeo.en_to_latlon` remembers (all grids together)."""


@functools.lru_cache(maxsize=LATLON_CACHE_SIZE)
def _en_to_latlon(geo: GridGeo, east_m: float, north_m: float) -> LatLon:
    return geo._solve_latlon(east_m, north_m)

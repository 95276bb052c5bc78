"""Geometry of the grid shared by sensors, metrics and the search map.

Cell `(ix, iy)` has its centre at `((ix + 0.5) * L_x, (iy + 0.5) * L_y)` km.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from scenarios import _grid
from scenarios.model import Area, ThreatSpec

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


@lru_cache(maxsize=64)
def _cell_size_km(area: Area) -> FloatArray:
    size = np.array([area.cell_km_x, area.cell_km_y])
    size.setflags(write=False)
    return size


def cell_centres_km(area: Area, cells: npt.ArrayLike) -> FloatArray:
    """Centres (..., 2) in km of integer cells (..., 2)."""
    c = np.asarray(cells, dtype=np.float64)
    return (c + 0.5) * _cell_size_km(area)


def vector_norm(v: FloatArray, *, keepdims: bool = False) -> FloatArray:
    """Length of vectors along the last axis.

    The same arithmetic as `np.linalg.norm(v, axis=-1)` (so results are bit
    for bit the same), without its per-call overhead in the per-step loop.
    """
    out: FloatArray = np.sqrt((v * v).sum(axis=-1, keepdims=keepdims))
    return out


KM_RESOLUTION_DIGITS = 6
"""Positions that cross the wire (priors, threats) are known to 1e-6 km (1 mm)."""


def quantize_km(value_km: float) -> float:
    """Round a position to the 1 mm the swarm's knowledge carries.

    A position sent as WGS84 and converted back differs from the original by
    far less than a millimetre, so rounding on both sides gives the same float
    in the simulator and on a vehicle.
    """
    return round(float(value_km), KM_RESOLUTION_DIGITS)


def sensed_threat(threat_id: int, centre_km: tuple[float, float], radius_km: float) -> ThreatSpec:
    """A threat as its detection describes it, to the 1 mm the wire carries (`quantize_km`).

    The one rounding of a threat: the simulator's snapshot, a vehicle's
    knowledge and the ground station's log all hold this circle.
    """
    return ThreatSpec(
        id=threat_id,
        centre_km=(quantize_km(centre_km[0]), quantize_km(centre_km[1])),
        radius_km=quantize_km(radius_km),
    )


def km_to_cell(area: Area, pos_km: npt.ArrayLike) -> IntArray:
    """The cell containing each position (..., 2), clipped to the grid."""
    p = np.asarray(pos_km, dtype=np.float64)
    idx = np.floor(p / np.array([area.cell_km_x, area.cell_km_y])).astype(np.int64)
    cell: IntArray = np.clip(idx, 0, np.array([area.cells_x - 1, area.cells_y - 1]))
    return cell


@lru_cache(maxsize=64)
def _disc_offsets(radius_km: float, cell_km_x: float, cell_km_y: float) -> IntArray:
    nx = int(np.floor(radius_km / cell_km_x))
    ny = int(np.floor(radius_km / cell_km_y))
    dx, dy = np.meshgrid(np.arange(-nx, nx + 1), np.arange(-ny, ny + 1), indexing="ij")
    keep = (dx * cell_km_x) ** 2 + (dy * cell_km_y) ** 2 <= radius_km**2 + 1e-9
    offsets = np.stack([dx[keep], dy[keep]], axis=1).astype(np.int64)
    offsets.setflags(write=False)
    return offsets


def disc_offsets(area: Area, radius_km: float) -> IntArray:
    """Cell offsets (K, 2) whose centres lie within `radius_km` of a cell's centre."""
    return _disc_offsets(float(radius_km), area.cell_km_x, area.cell_km_y)


def stamp_discs(
    grid: npt.NDArray[np.generic],
    area: Area,
    cells: npt.ArrayLike,
    radius_km: float,
    value: float | bool,
) -> int:
    """Set `grid[cell]` to `value` for every cell centre within `radius_km` of a cell in `cells`.

    `cells` are the integer centre cells (N, 2) of the discs, for instance the
    UAVs' positions: a UAV flies over its cell's centre, so the cells it senses
    are those whose centres lie within R of it (eq. 2, Algorithm 1 lines 10-15).
    `grid` is a C-contiguous bool or float64 grid. Returns how many cells
    changed (for a bool grid: how many were newly set).
    """
    c = np.ascontiguousarray(cells, dtype=np.int64).reshape(-1, 2)
    offsets = disc_offsets(area, radius_km)
    if grid.dtype == np.bool_:
        return int(_grid.stamp(grid.view(np.uint8), c, offsets, np.uint8(bool(value))))
    return int(_grid.stamp(np.asarray(grid, dtype=np.float64), c, offsets, float(value)))


def cells_in_circles(
    area: Area, centres_km: npt.ArrayLike, radii_km: npt.ArrayLike, *, strict: bool = True
) -> BoolArray:
    """Mask (cells_x, cells_y) of cells whose centre lies inside any circle.

    Each circle is tested on the cells of its bounding box (and a cell more on
    every side) only: a cell farther out along x or y is farther than r. The masks
    are remembered (the threats of a scenario are the same in every run); each
    call gets its own copy.
    """
    centres = np.asarray(centres_km, dtype=np.float64).reshape(-1, 2)
    radii = np.asarray(radii_km, dtype=np.float64).reshape(-1)
    key = (tuple(centres.ravel().tolist()), tuple(radii.tolist()))
    return _circles_mask(area, *key, strict).copy()


@lru_cache(maxsize=256)
def _circles_mask(
    area: Area, centres_flat_km: tuple[float, ...], radii_km: tuple[float, ...], strict: bool
) -> BoolArray:
    """`cells_in_circles`, read-only: the centres as x0, y0, x1, y1, ..."""
    centres = np.array(centres_flat_km, dtype=np.float64).reshape(-1, 2)
    radii = np.array(radii_km, dtype=np.float64)
    xs = (np.arange(area.cells_x) + 0.5) * area.cell_km_x
    ys = (np.arange(area.cells_y) + 0.5) * area.cell_km_y
    mask = np.zeros((area.cells_x, area.cells_y), dtype=bool)
    for (cx, cy), r in zip(centres, radii, strict=True):
        x0, x1 = _cell_span(cx, r, area.cell_km_x, area.cells_x)
        y0, y1 = _cell_span(cy, r, area.cell_km_y, area.cells_y)
        d2 = (xs[x0:x1, None] - cx) ** 2 + (ys[None, y0:y1] - cy) ** 2
        mask[x0:x1, y0:y1] |= d2 < r * r if strict else d2 <= r * r
    mask.setflags(write=False)
    return mask


def _cell_span(centre_km: float, radius_km: float, cell_km: float, cells: int) -> tuple[int, int]:
    """Cell indices [lo, hi) along one axis whose centres may lie within `radius_km` (every
    cell when the circle is not finite: the comparisons then decide, as for any cell)."""
    reach_km = abs(radius_km)
    if not (math.isfinite(centre_km) and math.isfinite(reach_km)):
        return 0, cells
    lo = math.floor((centre_km - reach_km) / cell_km) - 1
    hi = math.ceil((centre_km + reach_km) / cell_km) + 1
    return min(max(lo, 0), cells), min(max(hi, 0), cells)

"""Partition of the area into N x N sub-areas (Sect. 2.3.1)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
import numpy.typing as npt

from scenarios import _grid
from scenarios.grid import km_to_cell
from scenarios.model import Area

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, kw_only=True)
class Partition:
    """Sub-area k = row * N + column covers cells x_edges[c]..x_edges[c+1]-1, y likewise."""

    n: int
    """N: sub-areas per side."""
    x_edges: IntArray
    """(N + 1,) cell boundaries along x."""
    y_edges: IntArray
    """(N + 1,) cell boundaries along y."""
    centres_km: FloatArray
    """(N * N, 2) geometric centre of each sub-area, km."""
    centre_cells: IntArray
    """(N * N, 2) the cell containing each centre."""

    @property
    def count(self) -> int:
        """Number of sub-areas N * N."""
        return self.n * self.n

    def values(self, s_map: FloatArray, mode: str) -> FloatArray:
        """eq. (12): part_value_k, the sum (or by default the mean) of s_map over sub-area k."""
        per_k = np.empty(self.count, dtype=np.float64)  # k = row * N + column
        _grid.block_sums(s_map, self.x_edges, self.y_edges, per_k)
        if mode == "sum":
            return per_k
        return per_k / self.sizes

    @cached_property
    def sizes(self) -> FloatArray:
        """(N * N,) cells in each sub-area."""
        return np.outer(np.diff(self.y_edges), np.diff(self.x_edges)).reshape(-1).astype(np.float64)

    def subarea_of(self, cell: tuple[int, int]) -> int:
        """Index of the sub-area containing `cell`."""
        c = int(np.searchsorted(self.x_edges, cell[0], side="right")) - 1
        r = int(np.searchsorted(self.y_edges, cell[1], side="right")) - 1
        return r * self.n + c


@lru_cache(maxsize=16)
def make_partition(area: Area, n: int) -> Partition:
    """Split the grid into n x n sub-areas of (nearly) equal cell counts (read-only arrays,
    made once per area and N: every run of a scenario shares them)."""
    x_edges = np.array([round(i * area.cells_x / n) for i in range(n + 1)], dtype=np.int64)
    y_edges = np.array([round(i * area.cells_y / n) for i in range(n + 1)], dtype=np.int64)
    cx = (x_edges[:-1] + x_edges[1:]) / 2.0 * area.cell_km_x
    cy = (y_edges[:-1] + y_edges[1:]) / 2.0 * area.cell_km_y
    centres = np.array([(x, y) for y in cy for x in cx], dtype=np.float64)
    centre_cells = km_to_cell(area, centres)
    for array in (x_edges, y_edges, centres, centre_cells):
        array.setflags(write=False)
    return Partition(
        n=n,
        x_edges=x_edges,
        y_edges=y_edges,
        centres_km=centres,
        centre_cells=centre_cells,
    )

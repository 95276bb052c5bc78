"""The cloud server's search map, Algorithm 1 (Sect. 2.3.2).

One UPDATE is one call of the compiled `scenarios._grid.SearchMapUpdate`,
which cites each line of Algorithm 1 where it computes it.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from scenarios import _grid
from scenarios.grid import cells_in_circles, disc_offsets
from scenarios.model import Area, ThreatSpec

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class SearchMap:
    """s_map over the grid: 0 never searched, 1 just searched, decaying by tau."""

    def __init__(
        self, area: Area, *, infimum: float, tau: float, gamma: float, radius_km: float
    ) -> None:
        self.area = area
        self.infimum = infimum
        self.tau = tau
        self.gamma = gamma
        self.radius_km = radius_km
        self.values: FloatArray = np.zeros((area.cells_x, area.cells_y))  # Alg. 1 line 2
        self._offsets = disc_offsets(area, radius_km)
        self._threat_mask = np.zeros((area.cells_x, area.cells_y), dtype=np.uint8)
        self._threat_cells = np.zeros(0, dtype=np.int64)
        """Flat indices of the cells in `_threat_mask`."""
        self._threat_ids: tuple[int, ...] = ()
        self._threats: tuple[ThreatSpec, ...] = ()
        """The threats of the last update, to skip `_threat_ids`' rebuild when unchanged."""
        self._update = _grid.SearchMapUpdate(self.values, self._offsets, tau, infimum, gamma)
        """Algorithm 1's UPDATE, compiled, bound to `values` (which is never replaced)."""
        self._update.set_threats(self._threat_mask, self._threat_cells)

    def update(
        self, uav_cells: IntArray, assigned_cells: IntArray, threats: tuple[ThreatSpec, ...]
    ) -> None:
        """One UPDATE of Algorithm 1.

        `uav_cells` (M, 2): cells of the live UAVs (their detect range is
        stamped, lines 10-12); `assigned_cells` (A, 2): destinations of the
        current assignments (the detect range there is stamped too, lines
        13-15); `threats`: the known threats (their range is set to gamma,
        lines 17-21).
        """
        if threats is not self._threats:  # the known threats change rarely
            self._threats = threats
            self._learn_threats(threats)
        self._update.update(
            np.ascontiguousarray(uav_cells, dtype=np.int64).reshape(-1, 2),
            np.ascontiguousarray(assigned_cells, dtype=np.int64).reshape(-1, 2),
        )

    def _learn_threats(self, threats: tuple[ThreatSpec, ...]) -> None:
        """The cells in the known threats' range (lines 17-21), when the threats changed."""
        ids = tuple(t.id for t in threats)
        if ids == self._threat_ids:
            return
        self._threat_ids = ids
        mask = cells_in_circles(
            self.area,
            [t.centre_km for t in threats],
            [t.radius_km for t in threats],
            strict=False,
        )
        self._threat_mask = mask.astype(np.uint8)
        self._threat_cells = np.flatnonzero(mask).astype(np.int64)
        self._update.set_threats(self._threat_mask, self._threat_cells)

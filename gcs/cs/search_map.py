"""The cloud server's search map, Algorithm 1 (Sect. 2.3.2)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from scenarios import _grid
from scenarios.grid import cells_in_circles, stamp_discs
from scenarios.model import Area

FloatArray = npt.NDArray[np.float64]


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
        self._threat_mask = np.zeros((area.cells_x, area.cells_y), dtype=bool)
        self._threat_key: tuple[tuple[float, float, float], ...] = ()

    def update(
        self,
        uav_cells: npt.ArrayLike,
        assigned_cells: npt.ArrayLike,
        threats: tuple[tuple[float, float, float], ...],
    ) -> None:
        """One UPDATE of Algorithm 1.

        `uav_cells` (M, 2): cells of the live UAVs (their detect range is
        stamped); `assigned_cells` (A, 2): destinations of the current
        assignments (the detect range there is stamped too, lines 13-15);
        `threats`: known threats as (x_km, y_km, radius_km).
        """
        s = self.values
        _grid.decay_floor(s, self.tau, self.infimum)  # lines 5-8
        stamp_discs(s, self.area, uav_cells, self.radius_km, 1.0)  # lines 10-12
        stamp_discs(s, self.area, assigned_cells, self.radius_km, 1.0)  # lines 13-15
        if threats != self._threat_key:
            self._threat_key = threats
            arr = np.array(threats, dtype=np.float64).reshape(-1, 3)
            self._threat_mask = cells_in_circles(self.area, arr[:, :2], arr[:, 2], strict=False)
        if threats:
            _grid.fill_where(s, self._threat_mask.view(np.uint8), self.gamma)  # lines 17-21

"""Mission metrics per iteration: J_T (eq. 1), J_E (eq. 2) and constraint violations.

Targets found and coverage are computed from what the ground station learns
(detections and positions), so a networked run computes them the same way.
Threat violations need the true threats: metrics may read the truth, planners
may not.

Coverage is reported two ways (docs/model.md, "Coverage"): `coverage` counts
the cells whose centre has been inside a live UAV's detection disc (eq. 2 as
written); `coverage_with_threats` also counts the cells inside a threat known to
the swarm, which Algorithm 1 gives a constant s_map = gamma and which no sensor
can reach from outside threat 3. The second is the reading we compare with the
paper's numbers: its 99.8 % with 20 UAVs is above the first one's ceiling.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from scenarios import _grid
from scenarios.grid import cell_centres_km, cells_in_circles, disc_offsets
from scenarios.model import Area, Scenario, ThreatSpec

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


@dataclass
class Curves:
    """Per-iteration values, index k = iteration 0..steps."""

    targets_found: list[int] = field(default_factory=list)
    """J_T(k) with all values 1: distinct targets detected up to k (eq. 1)."""
    targets_value: list[float] = field(default_factory=list)
    """J_T(k) with the targets' values v_i (eq. 1)."""
    coverage: list[float] = field(default_factory=list)
    """J_E(k): fraction of cells ever inside a detection disc up to k (eq. 2)."""
    coverage_with_threats: list[float] = field(default_factory=list)
    """J_E(k) counting the cells inside threats known at k as searched too."""
    threat_violations: list[int] = field(default_factory=list)
    """Cumulative UAV-iterations spent inside any true threat."""
    shared_cells: list[int] = field(default_factory=list)
    """Cells holding two or more live UAVs at k (constraint C_c broken)."""
    alive: list[int] = field(default_factory=list)
    """UAVs alive at k."""


class MissionMetrics:
    """Accumulates the metrics of one run, one snapshot at a time."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        a = scenario.area
        shape = (a.cells_x, a.cells_y)
        self.searched = np.zeros(shape, dtype=bool)  # grid(m, n) of eq. (2)
        self._with_threats = np.zeros(shape, dtype=bool)
        self._cells = a.cells_x * a.cells_y
        self._offsets = disc_offsets(a, scenario.sensor_radius_km)
        self._scratch = np.zeros(shape, dtype=np.int64)
        self._searched_n = 0
        self._with_threats_n = 0
        self.values = {t.id: t.value for t in scenario.targets}
        self.found_step: dict[int, int] = {}
        self._found_value = 0.0
        self.curves = Curves()
        self._inside = {t.id: _strictly_inside(scenario, t) for t in scenario.threats}
        self._inside_any = np.zeros(shape, dtype=bool)
        for mask in self._inside.values():
            self._inside_any |= mask
        self._inside_known = np.zeros(shape, dtype=bool)
        self._known: set[int] = set()
        self._step = _grid.MetricsStep(
            self.searched.view(np.uint8),
            self._with_threats.view(np.uint8),
            self._inside_any.view(np.uint8),
            self._inside_known.view(np.uint8),
            self._offsets,
            self._scratch,
        )
        """The compiled snapshot, bound to the grids above (updated in place, never replaced)."""
        self.threat_violations = 0
        self.threat_violations_known = 0
        """Violations of a threat already known to the swarm (constraint C_r broken)."""
        self.shared_cells = 0
        """Sum over iterations of the cells holding two or more live UAVs."""

    def record(
        self,
        step: int,
        live_cells: IntArray,
        detected_ids: list[int],
        known: dict[int, ThreatSpec],
    ) -> None:
        """Add snapshot `step`: the live UAVs at `live_cells` (M, 2), C-contiguous int64, and
        the targets first detected at this step.

        `known` are the threats known to the swarm after this step's reports:
        their cells count for `coverage_with_threats` from this step on, and a
        UAV inside one known before this step broke constraint C_r.
        """
        new_s, new_w, violations, violations_known, shared = self._step.record(live_cells)
        self._searched_n += new_s
        self._with_threats_n += new_w
        self.threat_violations += violations
        self.threat_violations_known += violations_known
        self.shared_cells += shared
        if len(known) > len(self._known):
            self._learn(known)
        for target_id in detected_ids:
            if target_id not in self.found_step:
                self.found_step[target_id] = step
                self._found_value += self.values[target_id]
        c = self.curves
        c.targets_found.append(len(self.found_step))
        c.targets_value.append(self._found_value)  # eq. (1)
        c.coverage.append(self._searched_n / self._cells)  # eq. (2)
        c.coverage_with_threats.append(self._with_threats_n / self._cells)
        c.threat_violations.append(self.threat_violations)
        c.shared_cells.append(shared)
        c.alive.append(live_cells.shape[0])

    def _learn(self, known: dict[int, ThreatSpec]) -> None:
        """Threats newly known: their cells count as searched for `coverage_with_threats`."""
        area = self.scenario.area
        for tid in sorted(set(known) - self._known):
            threat = known[tid]
            mask = cells_in_circles(area, [threat.centre_km], [threat.radius_km], strict=False)
            self._with_threats_n += int(np.count_nonzero(mask & ~self._with_threats))
            self._with_threats |= mask
            if tid in self._inside:
                self._inside_known |= self._inside[tid]
            self._known.add(tid)


def _strictly_inside(scenario: Scenario, threat: ThreatSpec) -> BoolArray:
    """(cells_x, cells_y): cells whose centre is strictly inside the true threat (read-only;
    the same for every run of a scenario, so computed once)."""
    return _inside_mask(scenario.area, threat)


@lru_cache(maxsize=64)
def _inside_mask(a: Area, threat: ThreatSpec) -> BoolArray:
    xs = cell_centres_km(a, np.stack([np.arange(a.cells_x), np.zeros(a.cells_x)], axis=-1))[:, 0]
    ys = cell_centres_km(a, np.stack([np.zeros(a.cells_y), np.arange(a.cells_y)], axis=-1))[:, 1]
    dx = xs[:, None] - threat.centre_km[0]
    dy = ys[None, :] - threat.centre_km[1]
    mask = np.asarray(np.sqrt(dx * dx + dy * dy) < threat.radius_km, dtype=bool)
    mask.setflags(write=False)
    return mask

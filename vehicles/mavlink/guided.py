"""One grid step of the airframe towards a goal, under constraints (3).

Why not the IAPF: outside a lockstep mission there is no search to plan, only
a point to fly to (a guided target, a waypoint, home) and then to circle, as
ArduPlane loiters at a guided point. The step uses the onboard planner's
candidate tiers (`vehicles.airframe`), so the turn limit, the area boundary
and the known threats come first, exactly as for an assignment; within the
best tier it takes the move whose direction is closest to the bearing of the
goal (eq. 15's rule with the goal's direction as the field), nearer cells
first on a tie. Eq. (14) alone, the nearest cell, is what a lockstep
assignment flies (`vehicles.iapf`); it never turns back for a goal behind the
aircraft (the simulator releases an assignment on arrival), so a loiter needs
the bearing. In the goal's cell the aircraft turns left: it circles the goal.
Without a goal it holds its heading as far as the constraints allow.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from scenarios.grid import cell_centres_km
from scenarios.model import Scenario, ThreatSpec
from vehicles.airframe import (
    TURNS,
    UNIT_DIRECTIONS,
    Moves,
    Swarm,
    blocked_cells,
    candidates,
    resolve,
    viability_kernel,
)

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_ALONE = np.zeros(1, dtype=np.int64)
_KEEP_PREFERENCE = (np.abs(TURNS).astype(np.float64) / 10.0)[None, :]
"""Straight first, then the gentlest turn (left before right: `TURNS` order)."""
_CIRCLE_PREFERENCE = np.where(TURNS == 1, 0.0, 1.0 + np.abs(TURNS))[None, :].astype(np.float64)
"""In the goal's cell: turn left, the tightest circle the turn limit allows."""
_AT_GOAL_KM = 1e-9


class KnownThreats:
    """The threat circles this aircraft knows of, and their obstacle grids (cached)."""

    def __init__(self, scenario: Scenario) -> None:
        self._scenario = scenario
        self._circles: dict[int, ThreatSpec] = {}
        self._cache: tuple[int, BoolArray, BoolArray] | None = None
        area = scenario.area
        self.scratch = np.zeros((area.cells_x, area.cells_y), dtype=np.int64)
        """The all-zero grid `vehicles.airframe.resolve` counts in (unused alone: no others)."""

    def __contains__(self, threat_id: int) -> bool:
        return threat_id in self._circles

    def __len__(self) -> int:
        return len(self._circles)

    def add(self, threat: ThreatSpec) -> bool:
        """Learn a threat; True when it was new."""
        if threat.id in self._circles:
            return False
        self._circles[threat.id] = threat
        return True

    def obstacles(self) -> tuple[BoolArray, BoolArray]:
        """Blocked cells and the viability kernel for the known threats."""
        if self._cache is None or self._cache[0] != len(self._circles):
            ids = sorted(self._circles)
            known = [self._circles[i] for i in ids]
            centres = np.array([t.centre_km for t in known], dtype=np.float64).reshape(-1, 2)
            radii = np.array([t.radius_km for t in known], dtype=np.float64)
            area = self._scenario.area
            blocked = blocked_cells(area, centres, radii)
            kernel = viability_kernel(area, self._scenario.max_turn_steps, blocked)
            self._cache = (len(self._circles), blocked, kernel)
        return self._cache[1], self._cache[2]


def grid_step(
    scenario: Scenario,
    cell: tuple[int, int],
    heading: int,
    goal_km: tuple[float, float] | None,
    threats: KnownThreats,
) -> Moves:
    """The next move (one aircraft) towards ``goal_km``, around it, or straight on without one."""
    area = scenario.area
    cells = np.array([cell], dtype=np.int64)
    headings = np.array([heading], dtype=np.int64)
    blocked, kernel = threats.obstacles()
    cand = candidates(
        cells=cells,
        headings=headings,
        uavs=_ALONE,
        max_turn_steps=scenario.max_turn_steps,
        blocked=blocked,
        kernel=kernel,
    )
    here_km = cell_centres_km(area, cells[0])
    to_goal = None if goal_km is None else np.array(goal_km) - here_km
    if to_goal is None:
        preference: FloatArray = _KEEP_PREFERENCE
    elif float(np.hypot(*to_goal)) < _AT_GOAL_KM:
        preference = _CIRCLE_PREFERENCE
    else:
        bearing = to_goal / np.hypot(*to_goal)
        cos = np.clip(UNIT_DIRECTIONS[cand.headings[0]] @ bearing, -1.0, 1.0)
        diag_km = float(np.hypot(area.size_km_x, area.size_km_y))
        dist = np.linalg.norm(cell_centres_km(area, cand.cells[0]) - np.array(goal_km), axis=-1)
        preference = (np.arccos(cos) + 1e-3 * dist / diag_km)[None, :]
    alone = Swarm(
        cells=cells, headings=headings, alive=np.ones(1, dtype=bool), scratch=threats.scratch
    )
    return resolve(
        cand,
        preference,
        _ALONE,
        alone,
        rule="snapshot",
        min_separation_km=0.0,
        cell_km=area.cell_km_x,
    )

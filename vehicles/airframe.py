"""Airframe kinematics on the 8-connected grid (Sect. 2.1, Fig. 1, constraints (3)).

A UAV's state is its cell and its heading, an index 0..7 of 45-degree sectors
counter-clockwise from east. Each iteration it moves one cell. From heading h
the moves within the turn limit phi_max (constraint C_m) are h-1, h, h+1 for
45 degrees: the dark cells of Fig. 1. A diagonal move covers sqrt(2) cells; we
accept that, as the paper's grid does.

Candidates are ranked in tiers so that the hard constraints come first:

  0  within the turn limit, viable, separated from the other UAVs
  1  within the turn limit, viable, too close to another UAV (C_c broken)
  2  within the turn limit, in the area and outside known threats, not viable
  3  as 2, too close to another UAV
  4  beyond the turn limit (C_m broken), in the area, outside known threats, separated
  5  as 4, too close to another UAV
  INFEASIBLE  outside the area (C_b) or inside a known threat (C_r)

A planner ranks its moves by the *pair* (tier // 2: 0, 1, 2, or 3 for
infeasible) and a preference; `resolve` then adds C_c and chooses. Under the
`step` separation rule (`uavs.separation_rule`) the UAVs choose in system-id
order and each keeps d_min from the cells already chosen at this iteration, so
no two UAVs end in one cell unless one has no separated move left; under
`snapshot` (release 0.1) each keeps d_min from the others' cells before the move.

"Viable" means the move leads to a state from which the UAV can fly on forever
within the turn limit without leaving the area or entering a known threat: the
viability kernel, computed once per set of known threats. With it a planner
never traps itself at a border or against a threat, so tiers 2-5 are
fallbacks that only another UAV in the way can force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from scenarios.grid import cells_in_circles
from scenarios.model import Area
from vehicles import _kernels

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

DIRECTIONS: IntArray = np.array(
    [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)], dtype=np.int64
)
"""Cell step (dx, dy) of each heading index."""
UNIT_DIRECTIONS: FloatArray = DIRECTIONS / np.linalg.norm(DIRECTIONS, axis=1, keepdims=True)
"""Unit vector of each heading index."""
TURNS: IntArray = np.array([0, 1, -1, 2, -2, 3, -3, 4], dtype=np.int64)
"""Heading changes in candidate order: straight first, left (counter-clockwise) before right.

This order is the fixed tie-break rule of every planner.
"""
INFEASIBLE: int = _kernels.INFEASIBLE
"""Tier of a move out of the area or into a known threat."""
SEPARATION_RULES = {"step": 0, "snapshot": 1}
"""`uavs.separation_rule` -> the rule number of `_kernels.resolve`."""


@lru_cache(maxsize=128)
def _kernel(cells_x: int, cells_y: int, max_turn_steps: int, blocked_bytes: bytes) -> BoolArray:
    blocked = np.frombuffer(blocked_bytes, dtype=bool).reshape(cells_x, cells_y)
    viable = np.empty((8, cells_x, cells_y), dtype=bool)
    _kernels.viability(blocked.view(np.uint8), max_turn_steps, viable.view(np.uint8))
    viable.setflags(write=False)
    return viable


def blocked_cells(
    area: Area, threat_centres_km: FloatArray, threat_radii_km: FloatArray
) -> BoolArray:
    """Cells a UAV may not enter: centre strictly inside a known threat (C_r)."""
    return cells_in_circles(area, threat_centres_km, threat_radii_km, strict=True)


def viability_kernel(area: Area, max_turn_steps: int, blocked: BoolArray) -> BoolArray:
    """(8, cells_x, cells_y): True where (heading, cell) can fly on forever.

    The greatest fixed point of "the state is not blocked and some move within
    the turn limit leads to a viable state". Cached per obstacle set.
    """
    return _kernel(
        area.cells_x,
        area.cells_y,
        max_turn_steps,
        np.ascontiguousarray(blocked, dtype=bool).tobytes(),
    )


@dataclass(slots=True, kw_only=True)
class Candidates:
    """The 8 possible moves of each of U UAVs, in `TURNS` order."""

    headings: IntArray
    """(U, 8) heading index after the move."""
    cells: IntArray
    """(U, 8, 2) cell after the move."""
    pair: IntArray
    """(U, 8) tier pair (module docstring): the tier without C_c; 3 is infeasible."""


def as_flags(grid: BoolArray) -> npt.NDArray[np.uint8]:
    """A boolean grid as the uint8 view the kernels read (no copy)."""
    return np.ascontiguousarray(grid).view(np.uint8)


def candidates(
    *,
    cells: IntArray,
    headings: IntArray,
    uavs: IntArray,
    max_turn_steps: int,
    blocked: BoolArray,
    kernel: BoolArray,
) -> Candidates:
    """The 8 moves of UAVs `uavs` (rows of `cells` (N, 2) and `headings` (N,)) with their pairs."""
    u = np.ascontiguousarray(uavs, dtype=np.int64)
    out_cells = np.empty((u.shape[0], 8, 2), dtype=np.int64)
    out_headings = np.empty((u.shape[0], 8), dtype=np.int64)
    out_pair = np.empty((u.shape[0], 8), dtype=np.int64)
    _kernels.candidate_pairs(
        u,
        np.ascontiguousarray(cells, dtype=np.int64),
        np.ascontiguousarray(headings, dtype=np.int64),
        as_flags(blocked),
        as_flags(kernel),
        max_turn_steps,
        out_cells,
        out_headings,
        out_pair,
    )
    return Candidates(headings=out_headings, cells=out_cells, pair=out_pair)


@dataclass(slots=True, kw_only=True)
class Moves:
    """The chosen move of each UAV."""

    headings: IntArray
    """(U,) new heading index."""
    cells: IntArray
    """(U, 2) new cell."""
    tier: IntArray
    """(U,) tier of the chosen move (INFEASIBLE: no move possible, the UAV stays)."""


@dataclass(slots=True, kw_only=True)
class Swarm:
    """The snapshot `resolve` keeps the UAVs apart in: every UAV's cell, heading and state."""

    cells: IntArray
    """(N, 2) cells."""
    headings: IntArray
    """(N,) heading indices."""
    alive: BoolArray
    """(N,) alive flags."""
    scratch: npt.NDArray[np.int64]
    """(cells_x, cells_y) all-zero int64 grid the kernels count occupants in (left zero)."""


def conflict_reach_km(min_separation_km: float, cell_km: float) -> float:
    """How near two UAVs must be now to possibly end within d_min after one move each."""
    return min_separation_km + 2.0 * math.hypot(cell_km, cell_km) + 1e-9


def resolve(
    c: Candidates,
    preference: FloatArray,
    chain: IntArray,
    swarm: Swarm,
    *,
    rule: str,
    min_separation_km: float,
    cell_km: float,
) -> Moves:
    """Pick each UAV's move: the best tier (C_c from `rule`), then the lowest `preference`.

    `chain` (C,) are the UAVs of the rows of `c` and `preference` (C, 8), in
    ascending index (system id) order; `preference` must lie in [0, 100). Ties
    go to the first candidate in `TURNS` order. Under the `step` rule the UAVs
    of one conflict component (within `conflict_reach_km` of each other, and
    those they link to) are resolved together (`_kernels.resolve`), so `chain`
    must hold whole components. A UAV with no feasible move stays where it is.
    """
    n = chain.shape[0]
    out_cells = np.empty((n, 2), dtype=np.int64)
    out_headings = np.empty(n, dtype=np.int64)
    out_tier = np.empty(n, dtype=np.int64)
    _kernels.resolve(
        np.ascontiguousarray(chain, dtype=np.int64),
        c.cells,
        c.headings,
        c.pair,
        np.ascontiguousarray(preference, dtype=np.float64),
        swarm.cells,
        swarm.headings,
        as_flags(swarm.alive),
        SEPARATION_RULES[rule],
        min_separation_km,
        cell_km,
        conflict_reach_km(min_separation_km, cell_km),
        swarm.scratch,
        out_cells,
        out_headings,
        out_tier,
    )
    return Moves(headings=out_headings, cells=out_cells, tier=out_tier)


def snapshot_tiers(
    c: Candidates, chain: IntArray, swarm: Swarm, *, min_separation_km: float, cell_km: float
) -> IntArray:
    """(C, 8) tiers under the `snapshot` rule: C_c against the others' cells before the move."""
    close = np.empty(c.pair.shape, dtype=np.uint8)
    _kernels.snapshot_close(
        np.ascontiguousarray(chain, dtype=np.int64),
        c.cells,
        swarm.cells,
        as_flags(swarm.alive),
        min_separation_km,
        cell_km,
        swarm.scratch,
        close,
    )
    return np.where(c.pair >= 3, INFEASIBLE, 2 * c.pair + close).astype(np.int64)

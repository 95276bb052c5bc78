"""The horizon planner's ground part: idle UAVs matched to unsearched blocks (docs/planners.md).

Ours, not the paper's. Each step the ground station keeps its own map of the
searched cells (every live UAV's sensor disc at every snapshot, and the cells
inside known threats) over square blocks of `horizon.block_km`. A UAV is
*ready* when it is alive and either has no goal and reports an idle state
(its best onboard path, `vehicles.horizon`) below `horizon.idle_value`, or
holds a goal whose block has been searched by others meanwhile. All ready
UAVs are matched at once to the blocks with at least `horizon.min_block_cells`
unsearched cells that no other UAV is bound for, by an optimal assignment
(the Hungarian method, `scipy.optimize.linear_sum_assignment`) maximising the
summed gain

    unsearched cells of the block / (distance to its goal cell + d_0).

A block's goal cell is its unsearched cell nearest the block's centre, so it
is never inside a known threat. A matched UAV gets the goal as any cloud
server's assignment (DO_REPOSITION over MAVLink); onboard, the UAV releases
it on arrival within the arrival radius or when the goal falls into a threat
(`vehicles.assignment`), exactly as HL-APF's. A UAV whose stale goal finds no
new block keeps it: a goal can only be replaced, never withdrawn, because the
vehicle holds the last one it was sent.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from gcs.cs.scheduler import Assignment, CsEvent, CsSnapshot, let_go
from protocol.states import AssignmentState
from scenarios.grid import cell_centres_km, cells_in_circles, stamp_discs
from scenarios.model import Scenario
from scenarios.priors import TargetPrior

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


class MatchingScheduler:
    """The horizon planner's cloud server. `step(snapshot)` once per iteration, in order."""

    def __init__(self, scenario: Scenario, priors: tuple[TargetPrior, ...]) -> None:
        a = scenario.area
        n = scenario.uavs.count
        self.scenario = scenario
        self.priors = priors
        self.searched = np.zeros((a.cells_x, a.cells_y), dtype=bool)
        """Cells whose centre was within R of a live UAV at some snapshot."""
        self._threat_cells = np.zeros((a.cells_x, a.cells_y), dtype=bool)
        self._n_threats = 0
        self.block_cells = max(1, round(scenario.horizon.block_km / a.cell_km_x))
        """Side of a block in cells."""
        self.blocks_x = math.ceil(a.cells_x / self.block_cells)
        self.blocks_y = math.ceil(a.cells_y / self.block_cells)
        self.goal = np.full((n, 2), -1, dtype=np.int64)
        """(N, 2) each UAV's goal cell, -1 for none."""
        self.block = np.full(n, -1, dtype=np.int64)
        """(N,) the block each UAV is bound for (x-major index), -1 for none."""
        self.releases: list[CsEvent] = []
        self._let_go = np.empty(n, dtype=np.int64)
        self.activated_step: int | None = 0
        """The matching runs from the first step (no CS_ACT)."""

    # -- books -------------------------------------------------------------
    def _absorb(self, snap: CsSnapshot) -> None:
        """Goals the UAVs released (arrived, goal in a threat) or lost with them."""
        for u in let_go(self.block, snap, self._let_go):
            alive = bool(snap.alive[u])
            self.releases.append(
                CsEvent(
                    uav_id=u,
                    step=snap.step,
                    state=(
                        AssignmentState(int(snap.assignment_state[u]))
                        if alive
                        else AssignmentState.NONE
                    ),
                    subarea=int(self.block[u]),
                    position_cell=(int(snap.cells[u, 0]), int(snap.cells[u, 1])),
                )
            )
            self.block[u] = -1
            self.goal[u] = -1

    def _open_cells(self, snap: CsSnapshot) -> BoolArray:
        """Cells neither searched nor inside a known threat, after this snapshot."""
        sc = self.scenario
        stamp_discs(self.searched, sc.area, snap.cells[snap.alive], sc.sensor_radius_km, True)
        if len(snap.threats) != self._n_threats:
            self._n_threats = len(snap.threats)
            self._threat_cells = cells_in_circles(
                sc.area,
                [t.centre_km for t in snap.threats],
                [t.radius_km for t in snap.threats],
                strict=False,
            )
        open_cells: BoolArray = ~(self.searched | self._threat_cells)
        return open_cells

    def block_values(self, open_cells: BoolArray) -> IntArray:
        """(blocks_x * blocks_y,) unsearched cells per block, x-major (block bx * blocks_y + by)."""
        b = self.block_cells
        a = self.scenario.area
        padded = np.zeros((self.blocks_x * b, self.blocks_y * b), dtype=np.int64)
        padded[: a.cells_x, : a.cells_y] = open_cells
        counts: IntArray = padded.reshape(self.blocks_x, b, self.blocks_y, b).sum(axis=(1, 3))
        return counts.reshape(-1)

    def goal_cell(self, open_cells: BoolArray, block: int) -> tuple[int, int]:
        """The unsearched cell of `block` nearest its centre (ties: lower x, then lower y)."""
        b = self.block_cells
        bx, by = divmod(block, self.blocks_y)
        x0, y0 = bx * b, by * b
        sub = open_cells[x0 : x0 + b, y0 : y0 + b]
        cells = np.argwhere(sub)
        centre = (np.array(sub.shape, dtype=np.float64) - 1.0) / 2.0
        k = int(np.argmin(((cells - centre) ** 2).sum(axis=1)))
        return int(x0 + cells[k, 0]), int(y0 + cells[k, 1])

    # -- the step ------------------------------------------------------------
    def step(self, snap: CsSnapshot) -> list[Assignment]:
        """Update the map, match the ready UAVs, and return this step's new goals."""
        hz = self.scenario.horizon
        self._absorb(snap)
        open_cells = self._open_cells(snap)
        values = self.block_values(open_cells)
        held = self.block >= 0
        stale = held & (values[np.maximum(self.block, 0)] < hz.min_block_cells)
        idle = ~held & (snap.field_magnitude < hz.idle_value) & (snap.step > 0)
        ready = np.flatnonzero(snap.alive & (idle | stale))
        if ready.size == 0:
            return []
        taken = np.zeros(values.shape[0], dtype=bool)
        taken[self.block[held & ~stale]] = True
        blocks = np.flatnonzero((values >= hz.min_block_cells) & ~taken)
        if blocks.size == 0:
            return []
        goals = np.array([self.goal_cell(open_cells, int(k)) for k in blocks], dtype=np.int64)
        area = self.scenario.area
        goal_km = cell_centres_km(area, goals)
        uav_km = cell_centres_km(area, snap.cells[ready])
        distance_km = np.sqrt(((uav_km[:, None, :] - goal_km[None, :, :]) ** 2).sum(axis=-1))
        gain = values[blocks][None, :] / (distance_km + hz.distance_offset_km)
        rows, cols = linear_sum_assignment(gain, maximize=True)
        out: list[Assignment] = []
        for r, c in zip(rows, cols, strict=True):
            u = int(ready[r])
            k = int(blocks[c])
            cell = (int(goals[c, 0]), int(goals[c, 1]))
            self.block[u] = k
            self.goal[u] = cell
            out.append(
                Assignment(
                    uav_id=u,
                    step=snap.step,
                    subarea=k,
                    centre_cell=cell,
                    centre_km=(float(goal_km[c, 0]), float(goal_km[c, 1])),
                    priority=float(gain[r, c]),
                )
            )
        return out

    def goal_cells(self) -> IntArray:
        """(N, 2) each UAV's goal cell, -1 without one (a copy)."""
        return self.goal.copy()

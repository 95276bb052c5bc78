"""The cloud server's scheduler: priority eq. (13), CS_ACT and cool-down (Sect. 2.3.3-2.3.5).

The interface is the one the networked ground station calls: each step it
passes a `CsSnapshot` of what it knows (the UAVs' reports, detections, known
threats) and gets back the new assignments. The scheduler keeps its own state
(the search map, who is assigned where, cool-downs) as arrays over the UAVs
and never sees the truth.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from gcs.cs import _priority
from gcs.cs.partition import Partition, make_partition
from gcs.cs.search_map import SearchMap
from protocol.states import AssignmentState
from scenarios.grid import cell_centres_km, vector_norm
from scenarios.model import Scenario, ThreatSpec
from scenarios.priors import PriorTrack, TargetPrior

IntArray = npt.NDArray[np.int64]
_RELEASED = int(AssignmentState.RELEASED_ARRIVED)
"""States from this one on let the assignment go (RELEASED_ARRIVED, RELEASED_THREAT)."""
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(slots=True, kw_only=True)
class CsSnapshot:
    """Everything the scheduler may use at one step: what the UAVs reported, as columns."""

    step: int
    """Iteration of the snapshot."""
    cells: IntArray
    """(N, 2) every UAV's cell (row u: UAV u)."""
    field_magnitude: FloatArray
    """(N,) |F_i| reported by the onboard planner: the idle state of eq. (13)."""
    assignment_state: IntArray
    """(N,) CS_flag as each UAV reports it (`AssignmentState`)."""
    alive: BoolArray
    """(N,) False once a UAV failed or its link was lost."""
    detected_target_ids: frozenset[int]
    """Ids of all targets detected so far."""
    threats: tuple[ThreatSpec, ...]
    """Known threats, in id order."""
    live_cells: IntArray | None = None
    """(M, 2) `cells[alive]`, C-contiguous, when the caller has it already (None: derived)."""


@dataclass(frozen=True, kw_only=True)
class Assignment:
    """The CS sends UAV `uav_id` to the centre of sub-area `subarea` (CS_flag = 1)."""

    uav_id: int
    """Who."""
    step: int
    """Snapshot at which it was decided."""
    subarea: int
    """Sub-area index k (row * N + column)."""
    centre_cell: tuple[int, int]
    """The cell containing the sub-area's centre."""
    centre_km: tuple[float, float]
    """Centre of `centre_cell`, km: the goal of eq. (14)."""
    priority: float
    """priority_value_k of eq. (13) that chose it."""


@dataclass
class CsEvent:
    """A release seen by the CS (for records and plots)."""

    uav_id: int
    step: int
    state: AssignmentState
    subarea: int
    position_cell: tuple[int, int] = field(default=(0, 0))


class CloudScheduler:
    """HL-APF's cloud server. `step(snapshot)` once per iteration, in order."""

    def __init__(self, scenario: Scenario, priors: tuple[TargetPrior, ...]) -> None:
        cs = scenario.cs
        n = scenario.uavs.count
        self.scenario = scenario
        self.partition: Partition = make_partition(scenario.area, cs.partitions)
        self.search_map = SearchMap(
            scenario.area,
            infimum=cs.s_map_infimum,
            tau=cs.tau,
            gamma=cs.gamma,
            radius_km=scenario.sensor_radius_km,
        )
        self.prior_target_ids = frozenset(p.target_id for p in priors)
        self._prior_track = PriorTrack(scenario, priors)
        self.prior_spent: set[int] = set()
        """Priors whose predicted position was searched in vain (`iapf.prior_expiry`)."""
        self.active = not cs.use_activation
        self.activated_step: int | None = None if cs.use_activation else 0
        self.subarea = np.full(n, -1, dtype=np.int64)
        """(N,) the sub-area each UAV is assigned to, -1 for none."""
        self.released_step = np.full(n, -1, dtype=np.int64)
        """(N,) the step of each UAV's last release, -1 for never."""
        self.releases: list[CsEvent] = []
        self._held = 0
        """How many UAVs hold a sub-area (`subarea >= 0`)."""
        self._goal_buf = np.full((n, 2), -1, dtype=np.int64)
        """(N, 2) each UAV's goal cell, -1 for none, kept with `subarea`."""
        self._goals: IntArray | None = None
        """A read-only copy of `_goal_buf` (`goal_cells`), None once the books changed."""
        self._held_cells: IntArray | None = None
        """The goal cells of the UAVs holding a sub-area, ascending; None once changed."""
        self._let_go = np.empty(n, dtype=np.int64)
        # Goals are the centres of the centre cells: a cell survives the trip over MAVLink
        # (DO_REPOSITION in degE7) exactly, so both drivers fly to the same point.
        self._centres_km = cell_centres_km(scenario.area, self.partition.centre_cells)
        self._chooser = _priority.Chooser(
            self.partition.x_edges,
            self.partition.y_edges,
            self._centres_km,
            self.search_map.values,
            self.subarea,
            self.released_step,
            mean=cs.part_value == "mean",
            cell_km=scenario.area.cell_km_x,
            w_p0=cs.w_p0,
            w_p1=cs.w_p1,
            w_p2=cs.w_p2,
            use_cooldown=cs.use_cooldown,
            n_cool=cs.n_cool,
            max_count=cs.max_assignments_per_step,
        )
        """eq. (12)-(13) and the readiness rule, compiled (`gcs.cs._priority`)."""

    def ready(self, alive: BoolArray, step: int) -> BoolArray:
        """(N,) ready (Sect. 2.3.5): alive, not assigned, and not in its cool-down (Sect. 2.4:
        not assigned in the N_cool iterations after its release), compiled (`Chooser.ready`)."""
        out = np.empty(self.subarea.shape[0], dtype=np.uint8)
        self._chooser.ready(_flags(alive), step, out)
        return out.view(bool)

    def _absorb(self, snap: CsSnapshot) -> None:
        """Update the books from the UAVs' reported assignment states."""
        if not self._held:
            return
        # released (arrived or centre in a threat), or lost / failed
        for u in let_go(self.subarea, snap, self._let_go):
            state = int(snap.assignment_state[u])
            alive = bool(snap.alive[u])
            # a lost or failed UAV gives its sub-area back at once, with no cool-down
            self.releases.append(
                CsEvent(
                    uav_id=u,
                    step=snap.step,
                    state=AssignmentState(state) if alive else AssignmentState.NONE,
                    subarea=int(self.subarea[u]),
                    position_cell=(int(snap.cells[u, 0]), int(snap.cells[u, 1])),
                )
            )
            self.subarea[u] = -1
            self._goal_buf[u] = -1
            self._held -= 1
            self._goals = self._held_cells = None
            if alive:
                self.released_step[u] = snap.step

    def step(self, snap: CsSnapshot) -> list[Assignment]:
        """Update the search map and return this step's new assignments."""
        self._absorb(snap)
        alive_cells = snap.cells[snap.alive] if snap.live_cells is None else snap.live_cells
        if self._held_cells is None:
            self._held_cells = self._goal_buf[self.subarea >= 0]
        self.search_map.update(alive_cells, self._held_cells, snap.threats)
        if self.scenario.iapf.prior_expiry == "searched":
            live_km = cell_centres_km(self.scenario.area, alive_cells)
            hit = self._prior_track.searched(snap.step, live_km)
            self.prior_spent |= {int(t) for t in self._prior_track.ids[hit]}
        if not self.active:
            pending = self.prior_target_ids - snap.detected_target_ids - self.prior_spent
            if len(pending) <= self.scenario.cs.activation_remaining_targets:  # Sect. 2.3.5
                self.active = True
                self.activated_step = snap.step
        if not self.active:
            return []
        chooser = self._chooser
        count = chooser.assign(
            np.ascontiguousarray(snap.cells, dtype=np.int64),
            np.ascontiguousarray(snap.field_magnitude, dtype=np.float64),
            _flags(snap.alive),
            snap.step,
        )
        if not count:
            return []
        self._held += count
        self._goals = self._held_cells = None
        out: list[Assignment] = []
        for k, u, value in zip(
            chooser.made_subarea[:count].tolist(),
            chooser.made_uav[:count].tolist(),
            chooser.made_priority[:count].tolist(),
            strict=True,
        ):
            cell = self.partition.centre_cells[k]
            self._goal_buf[u] = cell
            centre = self._centres_km[k]
            out.append(
                Assignment(
                    uav_id=u,
                    step=snap.step,
                    subarea=k,
                    centre_cell=(int(cell[0]), int(cell[1])),
                    centre_km=(float(centre[0]), float(centre[1])),
                    priority=value,
                )
            )
        return out

    def priorities(self, snap: CsSnapshot, ready: IntArray) -> FloatArray:
        """eq. (13) for every (sub-area, ready UAV): w_p0 part_value_k + w_p1 d_ik + w_p2 F_i.

        The minimum over UAVs of each row is priority_value_k; the argmin of the
        whole table names both the sub-area and the UAV. Sub-areas already
        assigned are +inf, so no sub-area goes to two UAVs at once.
        """
        cs = self.scenario.cs
        part_value = self.partition.values(self.search_map.values, cs.part_value)  # eq. (12)
        pos = cell_centres_km(self.scenario.area, snap.cells[ready])
        d = vector_norm(self._centres_km[:, None, :] - pos[None, :, :])
        f = snap.field_magnitude[ready]
        table: FloatArray = (
            cs.w_p0 * part_value[:, None] + cs.w_p1 * d + cs.w_p2 * f[None, :]
        )  # eq. (13)
        table[self.subarea[self.subarea >= 0], :] = np.inf
        return table

    def best(self, snap: CsSnapshot, ready: IntArray) -> tuple[int, int, float] | None:
        """(sub-area, UAV, priority) of the minimum of `priorities`; None when none is finite.

        Compiled (`gcs.cs._priority.Chooser.best`): the same sums and values
        as the table, in the same order, for the ready UAVs only. Ties: the
        lower sub-area, then the lower UAV id. `step` makes up to
        `cs.max_assignments_per_step` of these choices in one compiled call
        (`Chooser.assign`).
        """
        taken = np.zeros(self.partition.count, dtype=np.uint8)
        taken[self.subarea[self.subarea >= 0]] = 1
        flags = np.zeros(snap.cells.shape[0], dtype=np.uint8)
        flags[ready] = 1
        k, u, value = self._chooser.best(
            np.ascontiguousarray(snap.cells, dtype=np.int64),
            np.ascontiguousarray(snap.field_magnitude, dtype=np.float64),
            flags,
            taken,
        )
        if k < 0 or not np.isfinite(value):
            return None
        return k, u, value

    def assignment_of(self, uav_id: int) -> int:
        """The sub-area UAV `uav_id` is assigned to, or -1."""
        return int(self.subarea[uav_id])

    def goal_cells(self) -> IntArray:
        """(N, 2) each UAV's goal: the centre cell of its sub-area, -1 without one (read-only)."""
        if self._goals is None:
            self._goals = self._goal_buf.copy()
            self._goals.setflags(write=False)
        return self._goals


def let_go(holding: IntArray, snap: CsSnapshot, work: IntArray) -> list[int]:
    """UAVs (ascending) that let go what they hold (`holding[u] >= 0`): they report a released
    state (arrived, goal in a threat), or they are lost or failed. `work` is (N,) scratch."""
    state = np.ascontiguousarray(snap.assignment_state, dtype=np.int64)
    count = _priority.let_go(holding, state, _flags(snap.alive), _RELEASED, work)
    out: list[int] = work[:count].tolist()
    return out


def _flags(alive: BoolArray) -> npt.NDArray[np.uint8]:
    """Alive flags as the uint8 view the kernels read."""
    return np.ascontiguousarray(alive, dtype=bool).view(np.uint8)

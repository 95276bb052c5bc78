"""What the swarm knows: priors, detections, known threats, the UAVs' tracks and goals.

Knowledge is not truth. A planner sees only this: the priors the ground station
sent, targets and threats reported by any UAV, and each UAV's position and
cloud-server goal at each snapshot. After every iteration the swarm shares a
`Snapshot` (in the simulator the loop builds it; over MAVLink it is the ground
station's relays) and every holder of a `SwarmKnowledge` absorbs it the same
way, so the simulator's one copy and each vehicle's own copy are equal at
every snapshot, bit for bit.

The state is plain arrays (the kernels of `vehicles._kernels` read them): the
UAVs' cells, headings, alive flags and goal cells; the search-repulsion
centres of eq. (7) with a bucket index for the kernels' local look-ups; the
known threats with their obstacle grids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from scenarios.grid import cell_centres_km
from scenarios.model import Scenario, ThreatSpec
from scenarios.priors import PriorTrack, TargetPrior
from vehicles import _kernels
from vehicles.airframe import (
    Candidates,
    Swarm,
    as_flags,
    blocked_cells,
    candidates,
    viability_kernel,
)

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

NO_GOAL = -1
"""A goal cell coordinate meaning "no assignment" (CS_flag = 0)."""


@dataclass(slots=True, kw_only=True)
class Snapshot:
    """What the swarm shares after iteration `step`: the ground station's relays of it."""

    step: int
    """The iteration it describes."""
    cells: IntArray
    """(N, 2) every UAV's cell after its move (a failed or lost UAV: its last cell)."""
    headings: IntArray
    """(N,) heading indices."""
    alive: BoolArray
    """(N,) alive flags."""
    goal_cells: IntArray
    """(N, 2) each UAV's cloud-server goal cell for the next iteration, `NO_GOAL` for none."""
    found: tuple[int, ...] = ()
    """Target ids some live UAV reported at this iteration."""
    threats: tuple[ThreatSpec, ...] = field(default=())
    """Threats some live UAV reported at this iteration (rounded by
    `scenarios.grid.sensed_threat`)."""


class SwarmKnowledge:
    """Shared knowledge of the swarm, updated one `Snapshot` at a time."""

    def __init__(self, scenario: Scenario, n_uavs: int, priors: tuple[TargetPrior, ...]) -> None:
        area = scenario.area
        self.scenario = scenario
        self.n_uavs = n_uavs
        self.priors = priors
        self.step = -1
        """The last snapshot absorbed (-1: none)."""
        self.cells = np.zeros((n_uavs, 2), dtype=np.int64)
        self.headings = np.zeros(n_uavs, dtype=np.int64)
        self.alive = np.ones(n_uavs, dtype=bool)
        self.goal_cells = np.full((n_uavs, 2), NO_GOAL, dtype=np.int64)
        self._goals_km = np.full((n_uavs, 2), np.nan)
        """(N, 2) the centres of `goal_cells`, km, NaN for none (kept with them)."""
        self.found_step: dict[int, int] = {}
        """Target id -> iteration it was first reported."""
        self.threats: dict[int, ThreatSpec] = {}
        """Known threats by id."""
        self.threat_step: dict[int, int] = {}
        """Threat id -> iteration it became known."""
        self.prior_spent_step: dict[int, int] = {}
        """Prior target id -> iteration its predicted position was searched in vain."""
        self.scratch = np.zeros((area.cells_x, area.cells_y), dtype=np.int64)
        """An all-zero grid the separation kernels count occupants in (they leave it zero)."""
        self._swarm = Swarm(
            cells=self.cells, headings=self.headings, alive=self.alive, scratch=self.scratch
        )
        self._priors = PriorTrack(scenario, priors)
        self._prior_gain = np.array(
            [scenario.iapf.k_att * p.value for p in priors], dtype=np.float64
        )
        self._prior_live = np.ones(len(priors), dtype=bool)
        self._n_prior_live = len(priors)
        self._live_gain = self._prior_gain
        """The gains of the live priors (`_prior_live`), kept with them."""
        self._n_srp = scenario.n_srp
        self._block = np.zeros((n_uavs, 2), dtype=np.float64)
        self._block_count = np.zeros(n_uavs, dtype=np.int64)
        self._block_alive = np.ones(n_uavs, dtype=bool)
        self._alive_flags = as_flags(self.alive)
        """`alive` as the uint8 view `_kernels.Observer` writes."""
        self._observer = _kernels.Observer(
            self.cells,
            self.headings,
            self._alive_flags,
            self.goal_cells,
            self._goals_km,
            self._block,
            self._block_count,
            as_flags(self._block_alive),
            area.cell_km_x,
            area.cell_km_y,
            NO_GOAL,
        )
        """`_kernels.Observer` bound to the arrays above (which are never replaced)."""
        self._srp_km = np.zeros((max(16, 4 * n_uavs), 2), dtype=np.float64)
        self._srp_birth = np.zeros(self._srp_km.shape[0], dtype=np.float64)
        self._srp_n = 0
        reach = srp_reach_km(scenario)
        self.srp_grid = BucketGrid.covering(scenario, reach)
        self._srp_start = np.zeros(self.srp_grid.count + 1, dtype=np.int64)
        self._srp_order = np.zeros(self._srp_km.shape[0], dtype=np.int64)
        self._srp_views: tuple[FloatArray, FloatArray, IntArray, IntArray] | None = None
        """`srp_sources`, kept until a centre is added (the same objects each step, so a
        bound kernel converts them once: `_kernels.IapfStep`)."""
        self._threat_arrays: tuple[FloatArray, FloatArray] = (
            np.zeros((0, 2), dtype=np.float64),
            np.zeros(0, dtype=np.float64),
        )
        """`threat_arrays`: one tuple until a threat is learnt (see `_srp_views`)."""
        self._obstacles: tuple[BoolArray, BoolArray] | None = None
        self._obstacle_flags: tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]] = (
            np.zeros((1, 1), dtype=np.uint8),
            np.zeros((1, 1, 1), dtype=np.uint8),
        )

    # -- updates ---------------------------------------------------------
    def absorb(self, snap: Snapshot) -> None:
        """Take in the snapshot of the next iteration: detections, threats, then positions.

        Steps must follow one another (0, 1, 2, ...).
        """
        if snap.step != self.step + 1:
            raise ValueError(f"absorb(step={snap.step}) after step {self.step}")
        found = False
        for target_id in sorted(set(snap.found)) if snap.found else ():
            if target_id not in self.found_step:
                self.found_step[target_id] = snap.step
                found = True
        new_threat = False
        for threat in sorted(snap.threats, key=lambda t: t.id) if snap.threats else ():
            if threat.id not in self.threats:
                self.threats[threat.id] = threat
                self.threat_step[threat.id] = snap.step
                new_threat = True
        if new_threat:
            ts = [self.threats[k] for k in sorted(self.threats)]
            self._threat_arrays = (
                np.array([t.centre_km for t in ts], dtype=np.float64),
                np.array([t.radius_km for t in ts], dtype=np.float64),
            )
            self._obstacles = None
        if self._observe(snap) or found:
            self._prior_live = np.array(
                [self.prior_is_live(p.target_id) for p in self.priors], dtype=bool
            )
            self._n_prior_live = int(np.count_nonzero(self._prior_live))
            self._live_gain = self._prior_gain[self._prior_live]

    def _observe(self, snap: Snapshot) -> bool:
        """Positions of snapshot k; every N_srp snapshots a search-repulsion centre per UAV.

        eq. (7): a centre is the mean of a UAV's positions over iterations
        k N_srp .. k N_srp + N_srp - 1, born at the block's last iteration. A UAV
        that dies mid-block leaves no centre for that block. Returns whether a
        prior was newly spent (`iapf.prior_expiry: searched`).
        """
        step = snap.step
        self.step = step
        self._observer.observe(  # it checks that each has a row per UAV
            np.ascontiguousarray(snap.cells, dtype=np.int64),
            np.ascontiguousarray(snap.headings, dtype=np.int64),
            np.ascontiguousarray(snap.alive, dtype=bool).view(np.uint8),
            np.ascontiguousarray(snap.goal_cells, dtype=np.int64),
        )
        spent = False
        # a prior that is not live was found or spent before: only the live ones can be spent
        if self.scenario.iapf.prior_expiry == "searched" and self._n_prior_live:
            searched = self._priors.searched(step, self.positions_km()[self.alive])
            for i in (searched & self._prior_live).nonzero()[0]:
                tid = int(self._priors.ids[i])
                if tid not in self.found_step and tid not in self.prior_spent_step:
                    self.prior_spent_step[tid] = step
                    spent = True
        if (step + 1) % self._n_srp == 0:
            centres = self._block / self._block_count[:, None]  # eq. (7)
            born = self._block_alive.nonzero()[0]
            self._add_srp(centres[born], step)
            self._block[:] = 0.0
            self._block_count[:] = 0
            np.copyto(self._block_alive, self.alive)
        return spent

    def _add_srp(self, centres: FloatArray, step: int) -> None:
        k = centres.shape[0]
        if k == 0:
            return
        need = self._srp_n + k
        if need > self._srp_km.shape[0]:
            cap = max(need, 2 * self._srp_km.shape[0])
            self._srp_km = np.resize(self._srp_km, (cap, 2))
            self._srp_birth = np.resize(self._srp_birth, cap)
            self._srp_order = np.zeros(cap, dtype=np.int64)
        self._srp_km[self._srp_n : need] = centres
        self._srp_birth[self._srp_n : need] = float(step)
        self._srp_n = need
        self._srp_views = None
        g = self.srp_grid
        _kernels.bucket_index(
            self._srp_km[:need], g.bucket_km, g.nbx, g.nby, self._srp_start, self._srp_order
        )

    # -- views for the planners ------------------------------------------
    def attraction_sources(self, step: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Predicted positions (S, 2) km, gains (S,) and L_uc (S,) km of the live priors.

        A prior is live until its target is detected or, with
        `iapf.prior_expiry: searched`, until it is spent (`PriorTrack.searched`).
        """
        live = self._prior_live
        if not self._n_prior_live:
            return np.zeros((0, 2)), np.zeros(0), np.zeros(0)
        pts = self._priors.predicted_km(step)
        luc = self._priors.l_uc_km(step)
        if self._n_prior_live == live.size:
            return pts, self._prior_gain, luc
        return pts[live], self._live_gain, luc[live]

    def prior_is_live(self, target_id: int) -> bool:
        """The prior still attracts: target not detected and prior not spent."""
        return target_id not in self.found_step and target_id not in self.prior_spent_step

    def srp_sources(self) -> tuple[FloatArray, FloatArray, IntArray, IntArray]:
        """Search-repulsion centres (S, 2) km, their birth iterations (S,), and their buckets.

        The buckets (`srp_grid`, CSR starts and order) let a kernel visit only
        the centres within reach of a UAV (eq. 8 acts within L_srp2).
        """
        views = self._srp_views
        if views is None:
            n = self._srp_n
            views = self._srp_km[:n], self._srp_birth[:n], self._srp_start, self._srp_order[:n]
            self._srp_views = views
        return views

    def threat_arrays(self) -> tuple[FloatArray, FloatArray]:
        """Known threats' centres (M, 2) km and radii (M,) km, in id order."""
        return self._threat_arrays

    def obstacles(self) -> tuple[BoolArray, BoolArray]:
        """Blocked cells and the viability kernel for the known threats (cached)."""
        if self._obstacles is None:
            centres, radii = self.threat_arrays()
            blocked = blocked_cells(self.scenario.area, centres, radii)
            kernel = viability_kernel(self.scenario.area, self.scenario.max_turn_steps, blocked)
            self._obstacles = (blocked, kernel)
            self._obstacle_flags = (as_flags(blocked), as_flags(kernel))
        return self._obstacles

    def moves(self, uavs: IntArray) -> Candidates:
        """The 8 candidate moves of UAVs `uavs` from this snapshot, with their tier pairs."""
        blocked, kernel = self.obstacles()
        return candidates(
            cells=self.cells,
            headings=self.headings,
            uavs=uavs,
            max_turn_steps=self.scenario.max_turn_steps,
            blocked=blocked,
            kernel=kernel,
        )

    def obstacle_flags(self) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]]:
        """`obstacles` as the uint8 views the kernels read."""
        self.obstacles()
        return self._obstacle_flags

    @property
    def undetected_prior_count(self) -> int:
        """How many priors are still live (neither detected nor spent)."""
        return self._n_prior_live

    def positions_km(self) -> FloatArray:
        """Every UAV's position (N, 2) km at the last snapshot."""
        return cell_centres_km(self.scenario.area, self.cells)

    def goals_km(self, uavs: IntArray) -> FloatArray:
        """(U, 2) the goal centres of UAVs `uavs` (ascending), km; NaN rows for no goal. A copy."""
        if uavs.shape[0] == self.n_uavs:  # every UAV, in order
            return self._goals_km.copy()
        out: FloatArray = self._goals_km[uavs]
        return out

    @property
    def alive_flags(self) -> npt.NDArray[np.uint8]:
        """`alive` as the uint8 view the kernels read (no copy)."""
        return self._alive_flags

    def swarm(self) -> Swarm:
        """The snapshot's cells, headings and alive flags for `vehicles.airframe.resolve`."""
        return self._swarm


@dataclass(frozen=True, kw_only=True)
class BucketGrid:
    """Square buckets over the area for the kernels' "who is within reach" look-ups."""

    bucket_km: float
    """Side of a bucket, km (at least the reach looked up, so 3 x 3 buckets suffice)."""
    nbx: int
    """Buckets along x."""
    nby: int
    """Buckets along y."""

    @property
    def count(self) -> int:
        """Number of buckets."""
        return self.nbx * self.nby

    @classmethod
    def covering(cls, scenario: Scenario, reach_km: float) -> BucketGrid:
        """Buckets of side `reach_km` (at least one cell) over the scenario's area."""
        a = scenario.area
        side = max(reach_km, a.cell_km_x)
        return cls(
            bucket_km=side,
            nbx=max(1, math.ceil(a.size_km_x / side)),
            nby=max(1, math.ceil(a.size_km_y / side)),
        )


def srp_reach_km(scenario: Scenario) -> float:
    """How far a searched-path centre can act on a UAV's 3 x 3 cells: L_srp2 + one diagonal."""
    return scenario.iapf.l_srp2_km + math.hypot(scenario.area.cell_km_x, scenario.area.cell_km_y)


def urp_reach_km(scenario: Scenario) -> float:
    """How far another UAV can act on a UAV's 3 x 3 cells (eq. 10's range) + one diagonal."""
    return scenario.iapf.urp_range_km + math.hypot(scenario.area.cell_km_x, scenario.area.cell_km_y)

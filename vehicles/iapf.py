"""The onboard IAPF planner: total field, decision rule eq. (15), CS transition eq. (14).

`IapfPlanner.rank` ranks the candidate moves of any set of UAVs from one
snapshot of the swarm's knowledge, in one call of the compiled kernel
`vehicles._kernels.iapf_rank`, which computes, for each UAV:

- the total field (eqs. 5 + 8 + 9 + 10) at the UAV's cell and its 8
  neighbours, from the priors (eq. 5 with L_max of eq. 6), the search-repulsion
  centres within reach (eqs. 7-8), the known threats (eq. 9) and the other
  live UAVs within reach (eq. 10);
- std(F_i) of eq. (15), the circular standard deviation of the 9 field
  directions, against phi_max / 2;
- the candidate moves with their constraint tier pairs (`vehicles.airframe`)
  and a preference: with an assignment, eq. (14) (distance to the sub-area
  centre); with a consistent field, eq. (15) (angle to the field); otherwise
  keep the heading (Sect. 2.4);
- |F_i| at the UAV's cell, the idle state the cloud server's eq. (13) reads.

`vehicles.step.onboard_step` then resolves the moves under C_c. A UAV's rows
depend only on its own inputs and the snapshot, so ranking it alone gives the
same numbers as ranking it with the whole swarm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from scenarios.model import Scenario
from vehicles import _kernels
from vehicles.airframe import SEPARATION_RULES, Candidates, conflict_reach_km
from vehicles.knowledge import BucketGrid, SwarmKnowledge, srp_reach_km, urp_reach_km

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


class Mode(IntEnum):
    """Which rule chose a UAV's move."""

    KEEP = 0
    """Field directions inconsistent (or no field): keep the heading (Sect. 2.4)."""
    FIELD = 1
    """eq. (15): the move closest to the field direction."""
    CS = 2
    """eq. (14): the move closest to the assigned sub-area centre."""


@dataclass(slots=True, kw_only=True)
class Ranking:
    """A planner's view of the moves of the UAVs it was asked about, before C_c."""

    candidates: Candidates
    """(C, 8) cells, headings and tier pairs."""
    preference: FloatArray
    """(C, 8) lower is better, in [0, 100)."""
    field_magnitude: FloatArray
    """(C,) |F_i| at the UAV's cell: the idle state of eq. (13)."""
    mode: IntArray
    """(C,) `Mode` of each decision."""


def kernel_params(scenario: Scenario) -> _kernels.IapfParams:
    """The scenario's IAPF constants as the kernel takes them."""
    ip = scenario.iapf
    area = scenario.area
    srp = BucketGrid.covering(scenario, srp_reach_km(scenario))
    urp = BucketGrid.covering(scenario, urp_reach_km(scenario))
    return _kernels.IapfParams(
        cell_km=area.cell_km_x,
        cells_x=area.cells_x,
        cells_y=area.cells_y,
        max_turn_steps=scenario.max_turn_steps,
        k_srp=ip.k_srp,
        beta=ip.beta,
        n_srp=scenario.n_srp,
        srp_age_in_periods=int(ip.srp_decay_unit == "period"),
        urp_at_uav=int(ip.urp_stencil == "uav"),
        l_srp1_km=ip.l_srp1_km,
        l_srp2_km=ip.l_srp2_km,
        k_trp=ip.k_trp,
        d_max_km=ip.d_max_km,
        d0_km=ip.d0_km,
        threat_floor_km=ip.threat_distance_floor_km,
        urp_b=ip.urp_b,
        urp_c_km=ip.urp_c_km,
        d_min_km=scenario.uavs.min_separation_km,
        urp_margin_km=ip.urp_distance_margin_km,
        urp_range_km=ip.urp_range_km,
        std_limit_rad=scenario.decision_std_limit_rad,
        l_max_km=scenario.l_max_km,
        diag_km=math.hypot(area.size_km_x, area.size_km_y),
        srp_bucket_km=srp.bucket_km,
        srp_nbx=srp.nbx,
        srp_nby=srp.nby,
        uav_bucket_km=urp.bucket_km,
        uav_nbx=urp.nbx,
        uav_nby=urp.nby,
    )


@dataclass(slots=True, kw_only=True)
class Decided:
    """The moves of the UAVs a planner decided, after the release check and C_c."""

    cells: IntArray
    """(C, 2) cell after the move."""
    headings: IntArray
    """(C,) heading index after the move."""
    tier: IntArray
    """(C,) constraint tier of the move (`vehicles.airframe`)."""
    field_magnitude: FloatArray
    """(C,) |F_i| at the UAV's cell: the idle state of eq. (13)."""
    assignment_state: IntArray
    """(C,) `AssignmentState` after the release check."""
    mode: IntArray
    """(C,) `Mode` of each decision."""


class IapfPlanner:
    """The improved APF of Sect. 2.2: stateless beyond the shared knowledge."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self._params = kernel_params(scenario)
        self._rule = SEPARATION_RULES[scenario.uavs.separation_rule]
        self._reach_km = conflict_reach_km(scenario.uavs.min_separation_km, scenario.area.cell_km_x)
        self._bound: SwarmKnowledge | None = None
        """The knowledge `_stepper` is bound to."""
        self._stepper: _kernels.IapfStep | None = None

    def decide(self, knowledge: SwarmKnowledge, chain: IntArray, goals_km: FloatArray) -> Decided:
        """`rank`, with the release check before and `vehicles.airframe.resolve` after, in one
        compiled call (`_kernels.IapfStep`): what `vehicles.step.onboard_step` would do with
        `rank`, at less cost. `goals_km` (C, 2) are the goals before the release (NaN: none);
        released ones become NaN."""
        n = chain.shape[0]
        stepper = self._stepper
        if stepper is None or self._bound is not knowledge:  # its arrays are never replaced
            stepper = self._stepper = _kernels.IapfStep(
                knowledge.cells,
                knowledge.headings,
                knowledge.alive_flags,
                knowledge.scratch,
                self._params,
                self.scenario.arrival_radius_km,
                self._rule,
                self._reach_km,
            )
            self._bound = knowledge
        step = knowledge.step
        prior_km, prior_gain, prior_luc = knowledge.attraction_sources(step)
        cells = np.empty((n, 2), dtype=np.int64)
        rows = np.empty((4, n), dtype=np.int64)
        magnitude = np.empty(n, dtype=np.float64)
        stepper.step(
            chain,
            goals_km,
            prior_km,
            prior_gain,
            prior_luc,
            knowledge.srp_sources(),
            knowledge.threat_arrays(),
            knowledge.obstacle_flags(),
            step,
            cells,
            rows,
            magnitude,
        )
        return Decided(
            cells=cells,
            headings=rows[0],
            tier=rows[1],
            field_magnitude=magnitude,
            assignment_state=rows[2],
            mode=rows[3],
        )

    def after_sensing(self, knowledge: SwarmKnowledge, sensed_uavs: IntArray) -> None:
        """Nothing to do: every field is derived from the knowledge."""

    def rank(self, knowledge: SwarmKnowledge, chain: IntArray, goals_km: FloatArray) -> Ranking:
        """Rank the moves of UAVs `chain` (ascending) given their goals (C, 2), NaN for none."""
        n = chain.shape[0]
        step = knowledge.step
        prior_km, prior_gain, prior_luc = knowledge.attraction_sources(step)
        srp_km, srp_birth, srp_start, srp_order = knowledge.srp_sources()
        thr_km, thr_r = knowledge.threat_arrays()
        blocked, viable = knowledge.obstacle_flags()
        cells = np.empty((n, 8, 2), dtype=np.int64)
        headings = np.empty((n, 8), dtype=np.int64)
        pair = np.empty((n, 8), dtype=np.int64)
        preference = np.empty((n, 8), dtype=np.float64)
        magnitude = np.empty(n, dtype=np.float64)
        mode = np.empty(n, dtype=np.int64)
        _kernels.iapf_rank(
            chain,
            knowledge.cells,
            knowledge.headings,
            knowledge.alive_flags,
            goals_km,
            prior_km,
            prior_gain,
            prior_luc,
            srp_km,
            srp_birth,
            srp_start,
            srp_order,
            thr_km,
            thr_r,
            blocked,
            viable,
            step,
            self._params,
            cells,
            headings,
            pair,
            preference,
            magnitude,
            mode,
        )
        return Ranking(
            candidates=Candidates(headings=headings, cells=cells, pair=pair),
            preference=preference,
            field_magnitude=magnitude,
            mode=mode,
        )

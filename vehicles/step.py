"""The onboard step: one function every driver calls (docs/architecture.md, "One step").

Iteration k of the swarm, from the snapshot of k - 1 that `share` put into the
knowledge (in the simulator for all UAVs, in a vehicle process for its own):

1. `onboard_step`: each asked-about UAV checks its assignment's release
   (`vehicles.assignment`), its planner ranks its moves (`OnboardPlanner.rank`:
   eq. 14 or 15 with the constraint tiers of (3)), and the moves are resolved
   under C_c (`vehicles.airframe.resolve`);
2. the UAVs move and sense (the driver: the truth in the simulator and the
   simulated vehicle, the aircraft's own sensor beside a real autopilot);
3. the ground station records the reports and relays the snapshot of k;
4. `share`: every knowledge absorbs it, then the planner updates its state.

Under the `step` separation rule C_c is resolved among the moves of the step,
in system-id order within each conflict component (UAVs that could end within
d_min of each other, and those they link to: `conflict_components`). A vehicle
ranks its UAVs' whole components, from the same snapshot and the relayed
goals, and so resolves its own moves exactly as the simulator resolves the
whole swarm: the networked run equals the in-process run by construction, not
by care.

Sans I/O, no clock, no global random state: plain data in, decisions out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vehicles import _kernels
from vehicles.airframe import conflict_reach_km, resolve
from vehicles.assignment import release_goals
from vehicles.iapf import Decided
from vehicles.knowledge import BucketGrid, Snapshot, SwarmKnowledge
from vehicles.planner import OnboardPlanner

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(slots=True, kw_only=True)
class StepResult:
    """The decisions of iteration `step` for the UAVs asked about, row by row."""

    step: int
    """The iteration decided."""
    uavs: IntArray
    """(U,) UAV indices, as asked."""
    cells: IntArray
    """(U, 2) cell after the move."""
    headings: IntArray
    """(U,) heading index after the move."""
    tier: IntArray
    """(U,) constraint tier of the move (`vehicles.airframe`; INFEASIBLE: it stayed)."""
    field_magnitude: FloatArray
    """(U,) |F_i| of the decision: the idle state of eq. (13)."""
    assignment_state: IntArray
    """(U,) `AssignmentState` after the release check (RELEASED_*: let go this step)."""
    mode: IntArray
    """(U,) `vehicles.iapf.Mode` of the decision."""


def share(knowledge: SwarmKnowledge, planner: OnboardPlanner, snapshot: Snapshot) -> None:
    """Absorb the swarm's snapshot of an iteration, then update the planner's state."""
    knowledge.absorb(snapshot)
    planner.after_sensing(knowledge, knowledge.alive.nonzero()[0])


def conflict_components(knowledge: SwarmKnowledge, uavs: IntArray) -> IntArray:
    """(N,) the conflict-component label of every live UAV linked to one of `uavs`, else -1.

    Two UAVs that move one cell each can end within d_min only if they are
    within d_min + 2 diagonals of each other now; under the `step` rule a UAV's
    move depends on every UAV its component joins it to (`_kernels.resolve`).
    The label is the component's smallest UAV index.
    """
    scenario = knowledge.scenario
    cell_km = scenario.area.cell_km_x
    reach = conflict_reach_km(scenario.uavs.min_separation_km, cell_km)
    grid = BucketGrid.covering(scenario, reach)
    label = np.empty(knowledge.n_uavs, dtype=np.int64)
    _kernels.conflict_components(
        np.ascontiguousarray(uavs, dtype=np.int64),
        knowledge.cells,
        knowledge.alive_flags,
        reach,
        cell_km,
        grid.bucket_km,
        grid.nbx,
        grid.nby,
        label,
    )
    return label


def decide_by_rank(
    knowledge: SwarmKnowledge, chain: IntArray, goals_km: FloatArray, *, planner: OnboardPlanner
) -> Decided:
    """The release check, `planner.rank` and C_c (`resolve`) for UAVs `chain` (ascending,
    whole conflict components): what `onboard_step` does for a planner without `decide`.

    `goals_km` (C, 2) are the goals before the release (NaN: none); released
    ones become NaN (onboard, before deciding: release on arrival or a centre
    in a known threat).
    """
    scenario = knowledge.scenario
    state = release_goals(knowledge, chain, goals_km)
    ranking = planner.rank(knowledge, chain, goals_km)
    moves = resolve(
        ranking.candidates,
        ranking.preference,
        chain,
        knowledge.swarm(),
        rule=scenario.uavs.separation_rule,
        min_separation_km=scenario.uavs.min_separation_km,
        cell_km=scenario.area.cell_km_x,
    )
    return Decided(
        cells=moves.cells,
        headings=moves.headings,
        tier=moves.tier,
        field_magnitude=ranking.field_magnitude,
        assignment_state=state,
        mode=ranking.mode,
    )


def onboard_step(
    knowledge: SwarmKnowledge,
    planner: OnboardPlanner,
    uavs: IntArray,
    *,
    own_goals_km: FloatArray | None = None,
) -> StepResult:
    """Decide iteration `knowledge.step + 1` for the live UAVs `uavs` (ascending).

    Goals are the relayed ones in `knowledge` (`Snapshot.goal_cells`);
    `own_goals_km` (U, 2), NaN for none, overrides them for `uavs` (a vehicle's
    own assignment as its ground station commanded it).
    """
    scenario = knowledge.scenario
    uavs = np.ascontiguousarray(uavs, dtype=np.int64)
    rule = scenario.uavs.separation_rule
    chain = uavs
    if (
        rule == "step"
        and scenario.uavs.min_separation_km > 0
        and uavs.shape[0] < int(np.count_nonzero(knowledge.alive))
    ):
        chain = np.flatnonzero(conflict_components(knowledge, uavs) >= 0).astype(np.int64)
    goals = knowledge.goals_km(chain)
    whole = chain.shape[0] == uavs.shape[0]
    rows = None if whole else np.searchsorted(chain, uavs)
    if own_goals_km is not None:
        goals[slice(None) if rows is None else rows] = own_goals_km
    fused = getattr(planner, "decide", None)
    if fused is not None:  # the same three steps in compiled calls (the IAPF's, HAPF-ACO's)
        d = fused(knowledge, chain, goals)
    else:
        d = decide_by_rank(knowledge, chain, goals, planner=planner)
    cells, headings, tier, state = d.cells, d.headings, d.tier, d.assignment_state
    magnitude, mode = d.field_magnitude, d.mode
    if rows is not None:
        cells, headings, tier = cells[rows], headings[rows], tier[rows]
        magnitude, state, mode = magnitude[rows], state[rows], mode[rows]
    return StepResult(
        step=knowledge.step + 1,
        uavs=uavs,
        cells=cells,
        headings=headings,
        tier=tier,
        field_magnitude=magnitude,
        assignment_state=state,
        mode=mode,
    )

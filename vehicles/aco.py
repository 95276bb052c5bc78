"""The HAPF-ACO baseline planner: TPM attraction, repulsion fields and an ACS transition rule.

HAPF-ACO as described in the HL-APF paper (Sect. 1, 2.2.2, 2.2.3, 3.2; ref.
[24], Zhen, Chen, Wen, Han, Aerospace Science and Technology 100 (2020)
105826), reconstructed: the original text was not available, so the rules
are the standard forms of MODEL-NOTES, labelled (R1)-(R8) and listed with
their parameters in docs/hapf-aco.md.

Per snapshot k (`after_sensing`): predict the TPM, update it in every live
UAV's sensor disc, relax and reduce the pheromone (`vehicles.aco_maps`).
Per decision (`rank`): force F = TPM attraction + eq. (9) + eq. (10) at the
UAV's cell; heuristic eta_j from the TPM mass in the disc at each candidate j
and the angle between move j and F; ACS pseudo-random proportional rule over
the candidates of the best constraint tier (`vehicles.airframe`). The pick is
ranked first, then the other moves by their probability, so that when C_c
takes the pick (`vehicles.airframe.resolve`) the UAV takes the likeliest move left.

Like the IAPF, `rank` is vectorised across UAVs and a UAV's row depends only
on its own inputs and the shared snapshot: the decision of UAV u at snapshot
k uses draws 2k and 2k + 1 of its own stream `rng(seed, Stream.ACO, u)`,
whatever other UAVs are decided in the same call and however often `rank`
is called. A vehicle deciding alone therefore moves as it does in the batch.
The planner reads only `knowledge`, never the truth.
"""

from __future__ import annotations

from functools import lru_cache, partial

import numpy as np
import numpy.typing as npt

from scenarios.grid import disc_offsets, km_to_cell
from scenarios.model import Area, Scenario
from scenarios.seeding import Stream, rng
from vehicles import _aco, _kernels, iapf
from vehicles.aco_maps import (
    disc_looks,
    initial_tpm,
    look_powers,
    pheromone_update,
    tpm_predict,
    tpm_update,
)
from vehicles.airframe import (
    INFEASIBLE,
    SEPARATION_RULES,
    UNIT_DIRECTIONS,
    Candidates,
    as_flags,
    candidates,
    conflict_reach_km,
    snapshot_tiers,
)
from vehicles.knowledge import SwarmKnowledge
from vehicles.step import decide_by_rank

__all__ = [
    "DRAWS_PER_DECISION",
    "AcoPlanner",
    "best_tier",
    "cell_distances_km",
    "disc_looks",
    "disc_mass",
    "heuristic",
    "initial_tpm",
    "pheromone_update",
    "power_code",
    "select",
    "tpm_attraction",
    "tpm_predict",
    "tpm_update",
    "transition_probabilities",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

DRAWS_PER_DECISION = 2
"""Uniform draws per UAV per decision: one for the ACS exploit test, one for the roulette."""


# -- the transition rule ---------------------------------------------------
def best_tier(tier: IntArray) -> BoolArray:
    """(U, 8): the candidates in each UAV's best available constraint tier.

    Only these may be taken (the range, turn, threat and separation
    constraints of (3) come first, as in the IAPF); a UAV with no feasible
    candidate gets an all-False row (compiled: `vehicles._aco.best_tier`).
    """
    t = np.ascontiguousarray(tier, dtype=np.int64)
    out = np.empty(t.shape, dtype=np.uint8)
    _aco.best_tier(t, INFEASIBLE, out)
    best: BoolArray = out.view(np.bool_)
    return best


def heuristic(
    disc_mass_j: FloatArray, move_unit: FloatArray, force: FloatArray, epsilon: float
) -> FloatArray:
    """(R6) eta_j = (eps + TPM mass in the disc at j) (eps + (1 + cos theta_j) / 2), (U, 8).

    theta_j is the angle between move j (`move_unit` (U, 8, 2)) and the force
    F (U, 2); cos theta_j is clipped to [-1, 1] against rounding. Without a
    force (|F| = 0) the direction term is 1/2 for every move, so only the TPM
    mass decides (compiled: `vehicles._aco.heuristic`).
    """
    mass = np.ascontiguousarray(disc_mass_j, dtype=np.float64)
    out = np.empty(mass.shape)
    _aco.heuristic(  # (R6)
        mass,
        np.ascontiguousarray(move_unit, dtype=np.float64),
        np.ascontiguousarray(force, dtype=np.float64).reshape(-1, 2),
        epsilon,
        out,
    )
    return out


def power_code(exponent: float) -> int:
    """How `vehicles._aco.candidate_weights` raises to `exponent`: 0 it cannot, else the code
    of numpy's fast path for `array ** exponent` (1: x, 2: x * x, 3: sqrt x).

    numpy computes these three exactly so (`tests/vehicles/test_aco_kernels.py`
    checks it); any other exponent, or one that is not a Python float, goes
    through `np.power` in `AcoPlanner` as before.
    """
    if type(exponent) is not float:
        return 0
    return {1.0: 1, 2.0: 2, 0.5: 3}.get(exponent, 0)


def transition_probabilities(
    tau_j: FloatArray, eta_j: FloatArray, feasible: BoolArray, alpha: float, beta: float
) -> FloatArray:
    """(R7) P_j = tau_j^alpha eta_j^beta / sum_l tau_l^alpha eta_l^beta over feasible l, (U, 8).

    Zero on infeasible candidates; each row with a feasible candidate sums to
    1 (uniform over the feasible ones should every weight underflow to 0); a
    row without one is all zero. The sum over a row is numpy's pairwise sum
    (compiled: `vehicles._aco.transition_probabilities`).
    """
    weight = np.ascontiguousarray(tau_j**alpha * eta_j**beta, dtype=np.float64)  # (R7)
    out = np.empty(weight.shape)
    _aco.transition_probabilities(
        weight, np.ascontiguousarray(feasible, dtype=np.bool_).view(np.uint8), out
    )
    return out


def select(probabilities: FloatArray, draws: FloatArray, q0: float) -> IntArray:
    """(R8) ACS pseudo-random proportional rule: index (U,) of the chosen candidate.

    `draws` (U, 2) are uniforms in [0, 1): with draw 0 < q0 the UAV exploits
    (argmax P_j, ties to the first candidate in `TURNS` order, straight first);
    otherwise it explores, taking the first j whose cumulative P exceeds draw
    1 (roulette wheel; rounding can leave the cumulative sum a hair below 1,
    so no further than the last positive P_j). Both draws are always consumed.
    Rows without a feasible candidate return 0 (`resolve` then keeps the UAV
    in place). Compiled: `vehicles._aco.select`.
    """
    p = np.ascontiguousarray(probabilities, dtype=np.float64)
    chosen = np.empty(p.shape[0], dtype=np.int64)
    _aco.select(p, np.ascontiguousarray(draws, dtype=np.float64), q0, chosen)  # (R8)
    return chosen


# -- the force --------------------------------------------------------------
def tpm_attraction(
    area: Area,
    tpm: FloatArray,
    blocked: BoolArray,
    cells: IntArray,
    k_att: float,
    threshold: float,
    range_km: float,
) -> FloatArray:
    """(R5) TPM attraction (U, 2) at `cells` (U, 2): sum of k_att p_c (x_c - x) / |x_c - x|.

    Over the cells c with p_c > threshold, within `range_km` of the UAV's
    cell centre x (centre distance, the rule of `scenarios.grid.disc_offsets`),
    other than x itself (no direction) and not inside a known threat (a UAV
    cannot search there, so that mass must not pull it in). Only the cells
    above the threshold are visited, usually a few hundred. The sums run
    along each UAV's own row over the same list of cells, in numpy's pairwise
    order (compiled: `vehicles._aco.tpm_attraction`), so a UAV alone gets the
    same force as in the batch.
    """
    out = np.empty((cells.shape[0], 2))
    _aco.tpm_attraction(  # (R5)
        np.ascontiguousarray(tpm, dtype=np.float64),
        np.ascontiguousarray(blocked, dtype=np.bool_).view(np.uint8),
        np.ascontiguousarray(cells, dtype=np.int64).reshape(-1, 2),
        k_att,
        threshold,
        range_km,
        area.cell_km_x,
        area.cell_km_y,
        cell_distances_km(area.cells_x, area.cells_y, area.cell_km_x, area.cell_km_y),
        out,
    )
    return out


def _step_kernel(scenario: Scenario, disc: IntArray, distances_km: FloatArray) -> _aco.AcoStep:
    """`_aco.AcoStep` with the constants of `scenario` (its disc offsets and distance table,
    the IAPF's constants of the repulsion fields)."""
    area = scenario.area
    ac = scenario.aco
    return _aco.AcoStep(
        unit=UNIT_DIRECTIONS,
        disc=disc,
        distances_km=distances_km,
        cells_x=area.cells_x,
        cells_y=area.cells_y,
        arrival_km=scenario.arrival_radius_km,
        max_turn_steps=scenario.max_turn_steps,
        rule=SEPARATION_RULES[scenario.uavs.separation_rule],
        d_min_km=scenario.uavs.min_separation_km,
        cell_km=area.cell_km_x,
        cell_km_y=area.cell_km_y,
        reach_km=conflict_reach_km(scenario.uavs.min_separation_km, area.cell_km_x),
        k_att=ac.k_att,
        threshold=ac.attraction_threshold,
        range_km=ac.attraction_range_km,
        epsilon=ac.epsilon,
        alpha_code=power_code(ac.alpha),
        beta_code=power_code(ac.beta),
        q0=ac.q0,
        infeasible=INFEASIBLE,
        diffusion=ac.diffusion,
        tau0=ac.tau0,
        rho=ac.rho,
        xi=ac.xi,
        tau_min=ac.tau_min,
        look_powers=partial(look_powers, ac.p_detect, ac.p_false),
        params=iapf.kernel_params(scenario),
    )


@lru_cache(maxsize=16)
def cell_distances_km(cells_x: int, cells_y: int, cell_km_x: float, cell_km_y: float) -> FloatArray:
    """(cells_x, cells_y) centre distance of two cells (a, b) cells apart (read-only; cached)."""
    out = np.empty((cells_x, cells_y))
    _aco.cell_distances(cell_km_x, cell_km_y, out)
    out.flags.writeable = False
    return out


def disc_mass(tpm: FloatArray, cells: IntArray, disc: IntArray) -> FloatArray:
    """TPM mass (...) in the sensor disc (offsets `disc`) around each of `cells` (..., 2).

    Cells outside the grid count 0; the sum runs over the disc's offsets in
    order, in numpy's pairwise order (compiled: `vehicles._aco.disc_mass`).
    """
    c = np.ascontiguousarray(cells, dtype=np.int64)
    out = np.empty(c.shape[:-1])
    _aco.disc_mass(
        np.ascontiguousarray(tpm, dtype=np.float64),
        c.reshape(-1, 2),
        np.ascontiguousarray(disc, dtype=np.int64),
        out.reshape(-1),
    )
    return out


# -- the planner ------------------------------------------------------------
class AcoPlanner:
    """HAPF-ACO as described in the HL-APF paper, reconstructed (docs/hapf-aco.md).

    State: the TPM and the pheromone map, both updated once per snapshot by
    `after_sensing`, and each UAV's pre-drawn uniforms. There is no cloud
    server: `decide` refuses an assignment.
    """

    def __init__(self, scenario: Scenario, seed: int) -> None:
        self.scenario = scenario
        self.seed = seed
        area = scenario.area
        self.tpm: FloatArray | None = None
        """(cells_x, cells_y) TPM, built from the priors at the first snapshot."""
        self.pheromone = np.full((area.cells_x, area.cells_y), scenario.aco.tau0, dtype=np.float64)
        """(cells_x, cells_y) pheromone map tau."""
        self.step = -1
        """The last snapshot the maps were brought to."""
        self._disc = disc_offsets(area, scenario.sensor_radius_km)
        self._draws = np.zeros((scenario.uavs.count, 0, DRAWS_PER_DECISION))
        self._streams = [rng(seed, Stream.ACO, u) for u in range(scenario.uavs.count)]
        self._params = iapf.kernel_params(scenario)
        self._distances_km = cell_distances_km(
            area.cells_x, area.cells_y, area.cell_km_x, area.cell_km_y
        )
        self._alpha_code = power_code(scenario.aco.alpha)
        self._beta_code = power_code(scenario.aco.beta)
        self._kernel = _step_kernel(scenario, self._disc, self._distances_km)
        """The compiled step and snapshot with this run's constants bound."""
        self._maps: tuple[FloatArray | None, FloatArray | None] = (None, None)
        """The TPM and pheromone arrays the kernel last updated in place (C-ordered floats)."""
        self._relax = 1.0 - scenario.aco.rho
        """(R4) the relaxation factor of one iteration without a snapshot."""
        self._field = int(iapf.Mode.FIELD)
        """The mode of every decision (the kernel keeps its work arrays per number of UAVs)."""

    # -- per snapshot ------------------------------------------------------
    def after_sensing(self, knowledge: SwarmKnowledge, sensed_uavs: IntArray) -> None:
        """Bring both maps to snapshot `knowledge.step` with the discs of `sensed_uavs`.

        TPM: one predict per iteration since the last snapshot (none at
        iteration 0), then one Bayesian look per sensed UAV. A look is a
        detection when a target first detected at this snapshot is attributed
        to it: knowledge says which targets were found, not by whom, so a
        new detection goes to the sensed disc holding the most predicted TPM
        mass (the most probable detector under the map; ties to the lowest
        index). Targets already found are not reported again, so later looks
        over them count as empty: the map forgets found targets, which suits
        a mission that counts distinct targets. n new detections at one
        snapshot flag the n sensed discs with the most mass. Pheromone: relax
        and reduce once per iteration.
        """
        step = knowledge.step
        if step <= self.step:
            raise ValueError(f"after_sensing at snapshot {step} after snapshot {self.step}")
        if self.tpm is None:
            ac = self.scenario.aco
            area = self.scenario.area
            prior_km = np.array([p.position_km for p in knowledge.priors], dtype=np.float64)
            prior_cells = km_to_cell(area, prior_km.reshape(-1, 2))
            self.tpm = initial_tpm(  # (R1)
                area, prior_cells, self.scenario.sensor_radius_km, ac.prior_mass, ac.background
            )
        tpm, pheromone = self.tpm, self.pheromone
        if tpm is not self._maps[0] or pheromone is not self._maps[1]:  # they change in place
            tpm = self.tpm = np.ascontiguousarray(tpm, dtype=np.float64)
            pheromone = self.pheromone = np.ascontiguousarray(pheromone, dtype=np.float64)
            self._maps = (tpm, pheromone)
        n_new = list(knowledge.found_step.values()).count(step)
        # (R2) predict (the map of iteration 0 is the prior), the detectors by the predicted
        # map, (R3) looks, (R4) pheromone; iterations without a snapshot only relax the
        # pheromone: tau_0 + (1 - rho)^n (tau - tau_0)
        self._kernel.snapshot_sensed(
            tpm,
            step - max(self.step, 0),
            knowledge.cells,
            sensed_uavs,
            n_new,
            pheromone,
            self._relax ** (step - self.step - 1),
        )
        self.step = step

    # -- per decision ------------------------------------------------------
    def _draws_to(self, step: int) -> FloatArray:
        """Every UAV's draws (N, S, 2) of decisions 0 .. S - 1, S > `step` (drawn as needed)."""
        have = self._draws.shape[1]
        if step >= have:
            extra = max(step + 1 - have, self.scenario.steps + 1 - have)
            more = np.stack([g.random((extra, DRAWS_PER_DECISION)) for g in self._streams])
            self._draws = np.concatenate([self._draws, more], axis=1)
        return self._draws

    def _uniforms(self, uav_idx: IntArray, step: int) -> FloatArray:
        """Draws (U, 2) of decision `step` of each UAV: entries 2 step, 2 step + 1 of its stream."""
        uniforms: FloatArray = self._draws_to(step)[uav_idx, step]
        return uniforms

    def force(self, knowledge: SwarmKnowledge, uav_idx: IntArray) -> FloatArray:
        """(R5') F (U, 2) at each UAV's cell: TPM attraction (R5) + eq. (9) + eq. (10).

        The repulsion fields and their constants are the IAPF's (the compiled
        `vehicles._kernels` fields, `scenario.iapf`): the HL-APF paper takes
        eq. (9) from ref. [24] itself.
        """
        if self.tpm is None:
            raise RuntimeError("AcoPlanner: after_sensing must run before the first decision")
        sc = self.scenario
        ac = sc.aco
        uav_idx = np.ascontiguousarray(uav_idx, dtype=np.int64)
        blocked, _ = knowledge.obstacle_flags()
        n = uav_idx.shape[0]
        f = np.empty((n, 2))
        _aco.tpm_attraction(  # (R5), as `tpm_attraction`
            np.ascontiguousarray(self.tpm, dtype=np.float64),
            blocked,
            np.ascontiguousarray(knowledge.cells[uav_idx]),
            ac.k_att,
            ac.attraction_threshold,
            ac.attraction_range_km,
            sc.area.cell_km_x,
            sc.area.cell_km_y,
            self._distances_km,
            f,
        )
        centres, radii = knowledge.threat_arrays()
        f_trp = np.empty((n, 2))
        f_urp = np.empty((n, 2))
        _kernels.repulsion_at(  # eq. (9), eq. (10)
            uav_idx,
            knowledge.cells,
            as_flags(knowledge.alive),
            centres,
            radii,
            self._params,
            f_trp,
            f_urp,
        )
        f += f_trp  # (R5'): (F_att + F_trp) + F_urp
        f += f_urp
        return f

    def tiers(self, knowledge: SwarmKnowledge, uav_idx: IntArray) -> tuple[Candidates, IntArray]:
        """The 8 moves of each UAV and the tiers its transition rule draws among.

        Under the `snapshot` separation rule C_c is known before the move and
        enters the tier; under `step` it is resolved after the choice
        (`vehicles.airframe.resolve`), so the tiers here leave it out.
        """
        sc = self.scenario
        blocked, kernel = knowledge.obstacles()
        cand = candidates(
            cells=knowledge.cells,
            headings=knowledge.headings,
            uavs=uav_idx,
            max_turn_steps=sc.max_turn_steps,
            blocked=blocked,
            kernel=kernel,
        )
        if sc.uavs.separation_rule == "snapshot":
            tier = snapshot_tiers(
                cand,
                uav_idx,
                knowledge.swarm(),
                min_separation_km=sc.uavs.min_separation_km,
                cell_km=sc.area.cell_km_x,
            )
        else:
            tier = np.empty(cand.pair.shape, dtype=np.int64)
            _aco.pair_tiers(cand.pair, INFEASIBLE, tier)  # 2 pair, or INFEASIBLE for pair 3
        return cand, tier

    def _weights(
        self, knowledge: SwarmKnowledge, uav_idx: IntArray
    ) -> tuple[Candidates, IntArray, FloatArray, FloatArray, FloatArray]:
        """Candidates, tiers, (R7) weights tau_j^alpha eta_j^beta (U, 8), F (U, 2) and |F| (U,)."""
        if self.tpm is None or knowledge.step != self.step:
            raise RuntimeError(
                f"AcoPlanner: maps at snapshot {self.step}, knowledge at {knowledge.step}: "
                "call after_sensing first"
            )
        ac = self.scenario.aco
        uav_idx = np.ascontiguousarray(uav_idx, dtype=np.int64)
        cand, tier = self.tiers(knowledge, uav_idx)
        force = self.force(knowledge, uav_idx)
        n = uav_idx.shape[0]
        tau_j = np.empty((n, 8))
        eta_j = np.empty((n, 8))
        weight = np.empty((n, 8))
        magnitude = np.empty(n)
        fast = _aco.candidate_weights(  # tau_j, (R6) eta_j, (R7) weights
            self.tpm,
            self.pheromone,
            cand.cells,
            cand.headings,
            UNIT_DIRECTIONS,
            self._disc,
            force,
            ac.epsilon,
            self._alpha_code,
            self._beta_code,
            tau_j,
            eta_j,
            weight,
            magnitude,
        )
        if not fast:  # an exponent without numpy's fast path: numpy's own power
            weight = np.ascontiguousarray(tau_j**ac.alpha * eta_j**ac.beta)  # (R7)
        return cand, tier, weight, force, magnitude

    def decide(
        self, knowledge: SwarmKnowledge, chain: IntArray, goals_km: FloatArray
    ) -> iapf.Decided:
        """`vehicles.assignment.release_goals`, `rank` and `vehicles.airframe.resolve`: what
        `vehicles.step.onboard_step` would do with `rank`, in one compiled call (the run's
        `_aco.AcoStep`: `_kernels.repulsion_at`, then `_aco.aco_step`), the same bits.
        `goals_km` (C, 2) are the goals before the release (NaN: none); released ones become
        NaN, and one left raises as in `rank`. An exponent without numpy's fast path takes
        that generic path."""
        if not (self._alpha_code and self._beta_code):
            return decide_by_rank(knowledge, chain, goals_km, planner=self)
        if self.tpm is None or knowledge.step != self.step:
            raise RuntimeError(
                f"AcoPlanner: maps at snapshot {self.step}, knowledge at {knowledge.step}: "
                "call after_sensing first"
            )
        return self._kernel.decide_knowledge(  # eq. (9), eq. (10) and `_aco.aco_step`
            knowledge,
            chain,
            goals_km,
            self.tpm,
            self.pheromone,
            self._draws_to(knowledge.step),
            iapf.Decided,
            self._field,
        )

    def probabilities(
        self, knowledge: SwarmKnowledge, uav_idx: IntArray
    ) -> tuple[Candidates, FloatArray, FloatArray]:
        """Candidates, transition probabilities P (U, 8) and force F (U, 2) of UAVs `uav_idx`."""
        cand, tier, weight, force, _ = self._weights(knowledge, uav_idx)
        p = np.empty(weight.shape)
        _aco.transition_probabilities(weight, best_tier(tier).view(np.uint8), p)  # (R7)
        return cand, p, force

    def rank(
        self, knowledge: SwarmKnowledge, chain: IntArray, goals_km: FloatArray
    ) -> iapf.Ranking:
        """Moves of UAVs `chain` ranked by the ACS rule; `goals_km` must be all NaN.

        The pick (R8) is ranked first (preference 0), then the other moves by
        their probability (preference 2 - P_j), so that when C_c takes the pick
        the UAV takes the likeliest move left. HAPF-ACO has no cloud server, so
        a goal means the planner was wired to a scheduler by mistake: it raises
        rather than silently ignoring it or borrowing eq. (14).
        """
        chain = np.ascontiguousarray(chain, dtype=np.int64).reshape(-1)
        goals = np.asarray(goals_km, dtype=np.float64).reshape(-1, 2)
        if not np.isnan(goals).all():
            raise ValueError("hapf-aco has no cloud server: goals_km must be all NaN")
        cand, tier, weight, _, magnitude = self._weights(knowledge, chain)
        p = np.empty(weight.shape)
        preference = np.empty(weight.shape)
        _aco.acs_choose(  # (R7), (R8)
            weight,
            tier,
            self._uniforms(chain, knowledge.step),
            self.scenario.aco.q0,
            INFEASIBLE,
            p,
            preference,
        )
        return iapf.Ranking(
            candidates=cand,
            preference=preference,
            field_magnitude=magnitude,
            mode=np.full(chain.shape[0], int(iapf.Mode.FIELD), dtype=np.int64),
        )

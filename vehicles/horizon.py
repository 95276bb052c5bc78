"""The horizon planner's onboard part: a receding-horizon search over the swarm's map.

Ours, not the paper's (docs/planners.md gives the rules, the reasoning and the
measurements). Every vehicle keeps the same `SearchBelief`, built from the
shared knowledge alone (the UAVs' positions at every snapshot, the reported
targets and threats, the priors):

- the cells already searched: whose centre was within R of a live UAV at some
  snapshot, or lies inside a known threat;
- for each live prior, the probability that its target is at a cell and has
  not been seen yet: a narrow Gaussian at the prior's position that spreads
  as the scenario's target motion says (a random walk diffuses; a prior with
  speed and heading is dead-reckoned) and is zeroed wherever a UAV looked;
- the value of a cell: `cell_value` if it was never searched, plus
  `target_value` times the prior probability in it.

Each decision (`HorizonPlanner.rank`) scores every path of `depth` moves
within the turn limit (the compiled `vehicles._horizon.horizon_scores`): the
discounted value of the cells its sensor discs cover first, cells another
UAV is about to cover on its present course counting `claim_factor` of their
value, plus, with a ground-station goal, `goal_value_per_km` for every km the
path's end gains on it. A move's preference is its best path's score; C_c is
resolved as for every planner (`vehicles.airframe.resolve`). The best score is
reported as the idle state: the ground station's matching (`gcs.cs.matching`)
sends a UAV whose best path is worth little to the blocks still unsearched.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from scenarios.grid import cells_in_circles, disc_offsets, km_to_cell, stamp_discs
from scenarios.model import Scenario
from scenarios.priors import PriorTrack, TargetPrior
from vehicles import _horizon
from vehicles.iapf import Mode, Ranking
from vehicles.knowledge import SwarmKnowledge

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

WORST_PREFERENCE = 95.0
"""Preference of a move no path starts with (beyond the turn limit, out of the area)."""
_SPAN = 90.0
"""Preferences of the scored moves run from 0 (the best path's) to this (the worst's)."""


def prior_diffusion(scenario: Scenario, prior: TargetPrior) -> float:
    """Share of a prior's probability that moves to the 4 neighbours of a cell per iteration.

    A target moving s cells per iteration in a uniformly random direction
    adds s^2 / 2 to its position's variance along each axis every iteration;
    so does the 5-point stencil with this share d = s^2. A heading kept with
    probability 1 - p between iterations correlates the moves and multiplies
    the long-run variance by (2 - p) / p (`target_motion.heading_redraw_probability`);
    a straight line (p = 0, or `heading_model: fixed`) is capped at d = 1, the
    stencil's stable limit. An unknown speed is uniform over the scenario's
    range: its root mean square is taken.
    """
    m = scenario.target_motion
    if prior.speed_m_s is not None:
        speed = prior.speed_m_s
    elif m.random_speed_max_m_s > m.random_speed_min_m_s:
        lo, hi = m.random_speed_min_m_s, m.random_speed_max_m_s
        speed = math.sqrt((hi**3 - lo**3) / (3.0 * (hi - lo)))
    else:
        speed = m.random_speed_max_m_s
    cells = speed * scenario.dt_s / 1000.0 / scenario.area.cell_km_x
    p = m.heading_redraw_probability if m.heading_model == "random_walk" else 0.0
    if p <= 0.0:
        return 1.0
    return min(1.0, cells * cells * (2.0 - p) / p)


class SearchBelief:
    """What the swarm has searched and where the prior targets may still be, as grids.

    Built from the shared knowledge alone, one snapshot at a time (`update`),
    so every vehicle's copy equals the simulator's bit for bit.
    """

    def __init__(self, scenario: Scenario, priors: tuple[TargetPrior, ...]) -> None:
        a = scenario.area
        self.scenario = scenario
        self.priors = priors
        self.step = -1
        """The last snapshot absorbed."""
        shape = (a.cells_x, a.cells_y)
        self.searched = np.zeros(shape, dtype=bool)
        """Cells whose centre was within R of a live UAV at some snapshot."""
        self.threat_cells = np.zeros(shape, dtype=bool)
        """Cells whose centre lies inside a known threat (they count as searched)."""
        self.prior_mass = np.zeros((len(priors), *shape), dtype=np.float64)
        """(P, X, Y) probability that prior p's target is at the cell and not yet seen."""
        self.value = np.zeros(shape, dtype=np.float64)
        """The value of each cell to a path that senses it first (module docstring)."""
        self._track = PriorTrack(scenario, priors)
        self._reckoned = np.array(
            [p.speed_m_s is not None and p.heading_rad is not None for p in priors], dtype=bool
        )
        self._survival = np.ones(len(priors), dtype=np.float64)
        """Probability that a dead-reckoned prior's target was not seen yet."""
        self._diffusion = np.array([prior_diffusion(scenario, p) for p in priors])
        self._live = np.ones(len(priors), dtype=bool)
        self._n_threats = 0
        self._scratch = np.zeros(shape, dtype=np.float64)
        self._now = np.zeros(shape, dtype=bool)

    def _blob(self, centre_km: FloatArray) -> FloatArray:
        """A Gaussian of `prior_spread_km` at `centre_km`, summing to 1 over the grid."""
        a = self.scenario.area
        sigma = self.scenario.horizon.prior_spread_km
        xs = (np.arange(a.cells_x) + 0.5) * a.cell_km_x - centre_km[0]
        ys = (np.arange(a.cells_y) + 0.5) * a.cell_km_y - centre_km[1]
        g: FloatArray = np.exp(-(xs[:, None] ** 2 + ys[None, :] ** 2) / (2.0 * sigma * sigma))
        total = g.sum()
        if total <= 0.0:  # a spread so small that every cell centre underflows: the cell
            g[tuple(km_to_cell(a, centre_km))] = 1.0
            return g
        out: FloatArray = g / total
        return out

    def update(self, knowledge: SwarmKnowledge, sensed_uavs: IntArray) -> None:
        """Bring the grids to snapshot `knowledge.step`; `sensed_uavs` looked at it."""
        step = knowledge.step
        if step <= self.step:
            raise ValueError(f"SearchBelief.update at snapshot {step} after {self.step}")
        sc = self.scenario
        self._carry_mass(step)
        now = self._now
        now[:] = False
        cells = knowledge.cells[np.asarray(sensed_uavs, dtype=np.int64)]
        stamp_discs(now, sc.area, cells, sc.sensor_radius_km, True)
        self.searched |= now
        self._clear_seen(knowledge, now)
        centres, radii = knowledge.threat_arrays()
        if radii.shape[0] != self._n_threats:
            self._n_threats = radii.shape[0]
            self.threat_cells = cells_in_circles(sc.area, centres, radii, strict=False)
        hz = sc.horizon
        open_cells = ~(self.searched | self.threat_cells)
        np.multiply(open_cells, hz.cell_value, out=self.value)
        if self._live.any():
            self.value += hz.target_value * self.prior_mass[self._live].sum(axis=0)
        self.step = step

    def _carry_mass(self, step: int) -> None:
        """Each live prior's blob at snapshot `step`: spread by diffusion, or dead-reckoned."""
        mass = self.prior_mass
        if self.step < 0:
            for i, p in enumerate(self.priors):
                mass[i] = self._blob(np.asarray(p.position_km, dtype=np.float64))
        else:
            for i in np.flatnonzero(self._live & ~self._reckoned).tolist():
                for _ in range(step - self.step):
                    _horizon.diffuse(mass[i], self._scratch, float(self._diffusion[i]))
                    np.copyto(mass[i], self._scratch)
        if self._reckoned.any():
            predicted = self._track.predicted_km(step)
            for i in np.flatnonzero(self._live & self._reckoned).tolist():
                mass[i] = self._survival[i] * self._blob(predicted[i])

    def _clear_seen(self, knowledge: SwarmKnowledge, now: BoolArray) -> None:
        """Found targets leave the belief; the cells seen `now` hold none of the rest."""
        mass = self.prior_mass
        for i in np.flatnonzero(self._live).tolist():
            if self.priors[i].target_id in knowledge.found_step:
                self._live[i] = False
                mass[i] = 0.0
                continue
            if self._reckoned[i]:  # what the discs saw of the blob is no longer possible
                self._survival[i] = max(0.0, self._survival[i] - float(mass[i][now].sum()))
            mass[i][now] = 0.0


class HorizonPlanner:
    """The horizon planner onboard: `SearchBelief` per snapshot, path search per decision."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.belief: SearchBelief | None = None
        """Built from the knowledge's priors at the first snapshot."""
        a = scenario.area
        self._disc = np.ascontiguousarray(disc_offsets(a, scenario.sensor_radius_km))
        self._mark = np.zeros((a.cells_x, a.cells_y), dtype=np.int64)
        self._claimed = np.zeros((a.cells_x, a.cells_y), dtype=np.uint8)
        hz = scenario.horizon
        reach_cells = 2 * (hz.depth + hz.claim_steps) + 2 * math.ceil(
            scenario.sensor_radius_km / a.cell_km_x
        )
        self._claim_reach_km = reach_cells * math.hypot(a.cell_km_x, a.cell_km_y)
        """Beyond this another UAV's claim cannot meet this UAV's paths."""

    def after_sensing(self, knowledge: SwarmKnowledge, sensed_uavs: IntArray) -> None:
        """Absorb snapshot `knowledge.step` into the belief."""
        if self.belief is None:
            self.belief = SearchBelief(self.scenario, knowledge.priors)
        self.belief.update(knowledge, sensed_uavs)

    def scores(
        self, knowledge: SwarmKnowledge, chain: IntArray, goals_km: FloatArray
    ) -> FloatArray:
        """(C, 8) the best path score of each move of UAVs `chain` in `TURNS` order (-inf: none)."""
        belief = self.belief
        if belief is None or belief.step != knowledge.step:
            raise RuntimeError(
                "HorizonPlanner: after_sensing must bring the belief to the knowledge's "
                f"snapshot {knowledge.step} first"
            )
        sc = self.scenario
        hz = sc.horizon
        chain = np.ascontiguousarray(chain, dtype=np.int64).reshape(-1)
        blocked, viable = knowledge.obstacle_flags()
        out = np.empty((chain.shape[0], 8), dtype=np.float64)
        _horizon.horizon_scores(
            chain,
            knowledge.cells,
            knowledge.headings,
            knowledge.alive_flags,
            belief.value,
            blocked,
            viable,
            self._disc,
            hz.depth,
            hz.discount,
            sc.max_turn_steps,
            np.ascontiguousarray(goals_km, dtype=np.float64).reshape(-1, 2),
            hz.goal_value_per_km,
            sc.area.cell_km_x,
            hz.claim_steps,
            hz.claim_factor,
            self._claim_reach_km,
            self._mark,
            self._claimed,
            out,
        )
        return out

    def rank(self, knowledge: SwarmKnowledge, chain: IntArray, goals_km: FloatArray) -> Ranking:
        """The moves of UAVs `chain` ranked by their best paths' scores (lower preference first).

        The best move gets preference 0, the worst scored one 90, moves no
        path starts with 95; the best score is the UAV's idle state.
        """
        chain = np.ascontiguousarray(chain, dtype=np.int64).reshape(-1)
        goals = np.ascontiguousarray(goals_km, dtype=np.float64).reshape(-1, 2)
        score = self.scores(knowledge, chain, goals)
        cand = knowledge.moves(chain)
        scored = np.isfinite(score)
        top = np.where(scored, score, -np.inf).max(axis=1)
        low = np.where(scored, score, np.inf).min(axis=1)
        any_scored = scored.any(axis=1)
        span = np.where(any_scored & (top > low), top - low, 1.0)
        gap = np.where(scored, top[:, None] - np.where(scored, score, 0.0), 0.0)
        preference = np.where(scored, _SPAN * gap / span[:, None], WORST_PREFERENCE)
        assigned = ~np.isnan(goals[:, 0])
        return Ranking(
            candidates=cand,
            preference=np.clip(preference, 0.0, WORST_PREFERENCE),
            field_magnitude=np.where(any_scored, top, 0.0),
            mode=np.where(assigned, int(Mode.CS), int(Mode.FIELD)).astype(np.int64),
        )

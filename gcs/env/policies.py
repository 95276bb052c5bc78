"""The classical planners as policies of the PettingZoo environment (`gcs.env.SearchEnv`).

A `PlannerPolicy` is a vehicle without the radio: it keeps its own
`SwarmKnowledge` from the relays each step's infos carry (`snapshot_of`),
exactly as a vehicle absorbs the ground station's relays, and asks an onboard
planner (`vehicles.planner.make_planner`: the IAPF, HAPF-ACO's or the horizon
planner's onboard part, without a cloud server) to rank every live UAV's
moves. Its actions are those rankings (`action_type="ranking"`), so the run
is the simulator's run of that planner for the seed, move for move; with
`action_type="move"` it gives each UAV its best move only, and C_c falls
back to the environment's nearest turn instead of the planner's next choice.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from gcs.env.search import SearchEnv, agent_name, snapshot_of
from protocol.states import Planner
from scenarios.priors import scenario_priors
from vehicles.knowledge import SwarmKnowledge
from vehicles.planner import OnboardPlanner, make_planner
from vehicles.step import share

FloatArray = npt.NDArray[np.float64]


class PlannerPolicy:
    """An onboard planner deciding for every agent of a `SearchEnv` from the relays alone."""

    def __init__(self, env: SearchEnv, planner: Planner = Planner.IAPF, seed: int = 0) -> None:
        """`seed` is the run's (HAPF-ACO draws its transitions from it)."""
        if planner is Planner.HL_APF:
            raise ValueError("hl-apf needs its cloud server; the environment has none: use iapf")
        s = env.scenario
        self.env = env
        self.flown = planner
        """Which planner decides."""
        self.planner: OnboardPlanner = make_planner(planner, s, seed)
        self.knowledge = SwarmKnowledge(s, s.uavs.count, scenario_priors(s))

    def observe(self, infos: dict[str, dict[str, Any]]) -> None:
        """Absorb the step's relays (any agent's info holds them; all hold the same)."""
        for info in infos.values():
            share(self.knowledge, self.planner, snapshot_of(info["snapshot"]))
            return

    def actions(self, agents: list[str]) -> dict[str, Any]:
        """Every listed agent's action for the next step."""
        if not agents:
            return {}
        uavs = np.array(sorted(int(a[4:]) for a in agents), dtype=np.int64)
        goals = np.full((uavs.shape[0], 2), np.nan)
        ranking = self.planner.rank(self.knowledge, uavs, goals)
        if self.env.action_type == "ranking":
            return {agent_name(int(u)): ranking.preference[i] for i, u in enumerate(uavs)}
        key = ranking.candidates.pair * 2000.0 + ranking.preference
        best = np.argmin(key, axis=1)
        return {agent_name(int(u)): int(best[i]) for i, u in enumerate(uavs)}


def fly(env: SearchEnv, policy: PlannerPolicy, seed: int) -> float:
    """One whole episode of `seed` with `policy`; returns the swarm's summed reward."""
    _, infos = env.reset(seed=seed)
    policy.observe(infos)
    total = 0.0
    while env.agents:
        _, rewards, _, _, infos = env.step(policy.actions(env.agents))
        total += sum(rewards.values())
        policy.observe(infos)
    return total

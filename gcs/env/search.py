"""The mission as a PettingZoo `ParallelEnv`: one agent per UAV, the simulator's world around them.

The world is the simulator's (`gcs.sim.World`: the truth, the mock sensor, the
failures, the ground station's `MissionLog`); the agents take the place of the
onboard planners. Each step:

1. the UAVs scheduled to fail at k are disabled (their agents terminate);
2. each live agent's action ranks its UAV's 8 candidate moves (`vehicles.airframe`,
   in `TURNS` order: straight, 45 degrees left, 45 right, 90 left, ...), the
   moves are resolved under the constraints of (3) exactly as every planner's are
   (`vehicles.airframe.resolve`: the constraint tiers first, then the agents'
   preferences, C_c among the moves of the step in UAV order), and the UAVs move;
3. the live UAVs sense and the ground station records the step (`World.report`).

Observations are what a vehicle knows after the ground station's relays of the
step: its index, every UAV's cell, heading and alive flag, the cells searched
so far and those inside known threats, the priors' predicted positions, and its
own 8 candidate moves with their mask (`action_mask` for `move` actions,
`move_mask` for rankings: the moves within the turn limit, in the area and
outside known threats). `infos[agent]["snapshot"]` carries the
relays themselves (`snapshot_of` turns them back into the
`vehicles.knowledge.Snapshot` a vehicle absorbs), so a policy can keep its own
`SwarmKnowledge` as a vehicle does (`gcs.env.policies`).

Rewards: `target_reward` for each target an agent's UAV reports first (the
ground station's rule: the lowest UAV index among those seeing it), plus
`cell_reward` for each cell first sensed at the step, shared equally among the
live UAVs whose discs cover it.

Seeding follows Gymnasium: `reset(seed=s)` flies the run of seed s (the same
run as `gcs simulate --seed s`) and seeds the environment's generator; a later
`reset()` without a seed draws the next run's seed from that generator.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Literal

import gymnasium
import numpy as np
import numpy.typing as npt
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from gcs.result import RunResult
from gcs.sim import World
from protocol.states import Planner
from scenarios import load_scenario
from scenarios.grid import disc_offsets, sensed_threat
from scenarios.model import Scenario
from scenarios.priors import PriorTrack, scenario_priors
from scenarios.seeding import MAX_SEED
from vehicles.airframe import TURNS, resolve
from vehicles.knowledge import Snapshot, SwarmKnowledge
from vehicles.step import StepResult

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
ActionType = Literal["move", "ranking"]

MAX_PREFERENCE = 99.999
"""Largest preference `vehicles.airframe.resolve` takes (it needs [0, 100))."""
_FEASIBLE_PAIR = 1
"""Tier pairs up to this are moves within the turn limit, in the area, outside known threats."""


def agent_name(uav: int) -> str:
    """The agent of UAV `uav`: `uav_0`, `uav_1`, ..."""
    return f"uav_{uav}"


def move_preferences(actions: IntArray) -> FloatArray:
    """(U, 8) preferences of `move` actions: the chosen move 0, the others by how far they
    turn from it (45-degree steps), ties in `TURNS` order; what C_c falls back to."""
    turns = TURNS[np.asarray(actions, dtype=np.int64)]
    apart = np.abs(((TURNS[None, :] - turns[:, None]) + 4) % 8 - 4).astype(np.float64)
    order = np.arange(8, dtype=np.float64)[None, :] / 100.0
    return np.where(apart == 0, 0.0, 1.0 + apart + order)


def snapshot_info(snap: Snapshot) -> dict[str, Any]:
    """The relays of a step as plain data (arrays, tuples) for `infos`."""
    return {
        "step": snap.step,
        "cells": np.array(snap.cells, dtype=np.int64),
        "headings": np.array(snap.headings, dtype=np.int64),
        "alive": np.array(snap.alive, dtype=bool),
        "goal_cells": np.array(snap.goal_cells, dtype=np.int64),
        "found": tuple(int(t) for t in snap.found),
        "threats": tuple((t.id, t.centre_km[0], t.centre_km[1], t.radius_km) for t in snap.threats),
    }


def snapshot_of(info: dict[str, Any]) -> Snapshot:
    """The `Snapshot` a vehicle would absorb from `snapshot_info`'s data."""
    return Snapshot(
        step=int(info["step"]),
        cells=np.asarray(info["cells"], dtype=np.int64),
        headings=np.asarray(info["headings"], dtype=np.int64),
        alive=np.asarray(info["alive"], dtype=bool),
        goal_cells=np.asarray(info["goal_cells"], dtype=np.int64),
        found=tuple(info["found"]),
        threats=tuple(sensed_threat(i, (x, y), r) for i, x, y, r in info["threats"]),
    )


class SearchEnv(ParallelEnv[str, dict[str, Any], Any]):
    """The search mission as a PettingZoo parallel environment (module docstring)."""

    def __init__(
        self,
        scenario: str | Scenario = "paper",
        *,
        action_type: ActionType = "move",
        target_reward: float = 1.0,
        cell_reward: float = 0.01,
    ) -> None:
        """`action_type` "move": Discrete(8), the move chosen (C_c falls back to the nearest
        turn, `move_preferences`); "ranking": a preference per move, lower first, as the
        classical planners rank them (`vehicles.airframe.resolve`)."""
        if action_type not in ("move", "ranking"):
            raise ValueError(f"action_type must be 'move' or 'ranking', got {action_type!r}")
        self.metadata = {"name": "hlapf_search_v0", "render_modes": [], "is_parallelizable": True}
        """PettingZoo's environment metadata (an instance attribute of `ParallelEnv`)."""
        self.scenario = load_scenario(scenario) if isinstance(scenario, str) else scenario
        self.action_type: ActionType = action_type
        self.target_reward = float(target_reward)
        self.cell_reward = float(cell_reward)
        self.mask_key = "action_mask" if action_type == "move" else "move_mask"
        """The observation's mask of the feasible moves: `action_mask`, the key PettingZoo's
        tests and masked policies sample a Discrete action with; `move_mask` for rankings."""
        n = self.scenario.uavs.count
        self.possible_agents = [agent_name(u) for u in range(n)]
        self.agents: list[str] = []
        self.seed: int | None = None
        """The run seed of the current episode."""
        self.world: World | None = None
        """The simulated world of the current episode."""
        self.knowledge: SwarmKnowledge | None = None
        """The ground station's relays absorbed: the knowledge every vehicle holds."""
        self.step_count = 0
        self._np_random: np.random.Generator | None = None
        self._priors = scenario_priors(self.scenario)
        self._track = PriorTrack(self.scenario, self._priors)
        self._disc = disc_offsets(self.scenario.area, self.scenario.sensor_radius_km)
        self._observations = self._observation_space()

    # -- spaces ----------------------------------------------------------------
    def _observation_space(self) -> gymnasium.spaces.Dict:
        s = self.scenario
        a = s.area
        n = s.uavs.count
        p = len(self._priors)
        grid = (a.cells_x, a.cells_y)
        top = np.array([a.cells_x - 1, a.cells_y - 1], dtype=np.int64)
        flags = functools.partial(gymnasium.spaces.Box, 0, 1, dtype=np.int8)
        obs = gymnasium.spaces.Dict(
            {
                "uav": gymnasium.spaces.Discrete(n),
                "step": gymnasium.spaces.Box(0, s.steps, (1,), dtype=np.int64),
                "cells": gymnasium.spaces.Box(
                    np.zeros((n, 2), dtype=np.int64), np.tile(top, (n, 1)), dtype=np.int64
                ),
                "headings": gymnasium.spaces.Box(0, 7, (n,), dtype=np.int64),
                "alive": flags((n,)),
                "searched": flags(grid),
                "no_fly": flags(grid),
                "priors_km": gymnasium.spaces.Box(
                    np.zeros((p, 2)),
                    np.tile([a.size_km_x, a.size_km_y], (p, 1)).astype(np.float64),
                    dtype=np.float64,
                ),
                "prior_live": flags((p,)),
                "moves": gymnasium.spaces.Box(
                    np.full((8, 2), -1, dtype=np.int64), np.tile(top + 1, (8, 1)), dtype=np.int64
                ),
                self.mask_key: flags((8,)),
            }
        )
        return obs

    @functools.cache  # noqa: B019 (one space object per agent, as PettingZoo asks)
    def observation_space(self, agent: str) -> gymnasium.spaces.Space[Any]:
        """Every agent's observation space (the same object for each call)."""
        return self._observations

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> gymnasium.spaces.Space[Any]:
        """Every agent's action space (one object per agent, so each can be seeded)."""
        if self.action_type == "move":
            return gymnasium.spaces.Discrete(8)
        return gymnasium.spaces.Box(0.0, MAX_PREFERENCE, (8,), dtype=np.float64)

    # -- episode -----------------------------------------------------------------
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]]]:
        """Start the run of `seed` (or of the next seed the environment's generator draws)."""
        if seed is not None:
            if not 0 <= seed <= MAX_SEED:
                raise ValueError(f"seed must be in 0..{MAX_SEED}, got {seed}")
            self._np_random, _ = seeding.np_random(seed)
            run_seed = int(seed)
        else:
            if self._np_random is None:
                self._np_random, _ = seeding.np_random()
            run_seed = int(self._np_random.integers(0, 2**63 - 1))
        s = self.scenario
        self.seed = run_seed
        self.world = World(s, Planner.IAPF, run_seed)
        self.knowledge = SwarmKnowledge(s, s.uavs.count, self._priors)
        self.step_count = 0
        self.agents = list(self.possible_agents)
        snap = self.world.report(0)
        self.knowledge.absorb(snap)
        return self._observe(), self._infos(snap)

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, dict[str, Any]],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Fail, move by the agents' actions, sense and record one iteration."""
        world, knowledge = self.world, self.knowledge
        if world is None or knowledge is None or not self.agents:
            raise RuntimeError("SearchEnv.step: call reset() first (the episode is over)")
        s = self.scenario
        k = self.step_count + 1
        acting = list(self.agents)
        world.fail(k)
        live = world.live()
        if live.size:
            world.move(self._resolve(live, actions))
        before = world.log.metrics.searched.copy()
        snap = world.report(k)
        knowledge.absorb(snap)
        self.step_count = k
        rewards = self._rewards(before, live, snap)
        done = k >= s.steps
        alive = world.alive
        terminations = {a: not bool(alive[int(a[4:])]) for a in acting}
        truncations = {a: done and not terminations[a] for a in acting}
        self.agents = [a for a in acting if not (terminations[a] or truncations[a])]
        observations = self._observe(acting)
        infos = self._infos(snap, acting)
        reward = {a: float(rewards[int(a[4:])]) for a in acting}
        return observations, reward, terminations, truncations, infos

    def result(self, planner: Planner | None = None) -> RunResult:
        """The record of the episode so far, as `gcs simulate` returns it, labelled `planner`
        (None: ``agents``, a policy of the caller's)."""
        if self.world is None:
            raise RuntimeError("SearchEnv.result: no episode (call reset() first)")
        return dataclasses.replace(self.world.result(0.0), planner=planner)

    # -- internals ---------------------------------------------------------------
    def _resolve(self, live: IntArray, actions: dict[str, Any]) -> StepResult:
        """The live UAVs' moves: the agents' preferences under the constraints of (3)."""
        knowledge = self.knowledge
        assert knowledge is not None
        s = self.scenario
        n = live.shape[0]
        if self.action_type == "move":
            chosen = np.array([int(actions.get(agent_name(int(u)), 0)) for u in live])
            if ((chosen < 0) | (chosen > 7)).any():
                raise ValueError(f"a move action is an index 0..7, got {sorted(set(chosen))}")
            preference = move_preferences(chosen)
        else:
            rows = [actions.get(agent_name(int(u))) for u in live]
            given = [np.zeros(8) if r is None else np.asarray(r, dtype=np.float64) for r in rows]
            if any(r.shape != (8,) for r in given):
                raise ValueError("a ranking action holds 8 preferences, one per move")
            preference = np.array(given, dtype=np.float64).reshape(n, 8)
            if not (np.isfinite(preference).all() and (preference >= 0).all()):
                raise ValueError("a ranking action holds 8 finite preferences >= 0")
            preference = np.minimum(preference, MAX_PREFERENCE)
        cand = knowledge.moves(live)
        moves = resolve(
            cand,
            preference,
            live,
            knowledge.swarm(),
            rule=s.uavs.separation_rule,
            min_separation_km=s.uavs.min_separation_km,
            cell_km=s.area.cell_km_x,
        )
        return StepResult(
            step=knowledge.step + 1,
            uavs=live,
            cells=moves.cells,
            headings=moves.headings,
            tier=moves.tier,
            field_magnitude=np.zeros(n),
            assignment_state=np.zeros(n, dtype=np.int64),
            mode=np.zeros(n, dtype=np.int64),
        )

    def _rewards(self, before: npt.NDArray[np.bool_], live: IntArray, snap: Snapshot) -> FloatArray:
        """(N,) each UAV's reward for the step (module docstring)."""
        world = self.world
        assert world is not None
        a = self.scenario.area
        n = self.scenario.uavs.count
        out = np.zeros(n, dtype=np.float64)
        for d in world.log.detections:
            if d.step == snap.step:
                out[d.uav] += self.target_reward
        new = world.log.metrics.searched & ~before
        if live.size == 0 or not new.any():
            return out
        cells = snap.cells[live][:, None, :] + self._disc[None, :, :]  # (L, K, 2)
        inside = (
            (cells[..., 0] >= 0)
            & (cells[..., 0] < a.cells_x)
            & (cells[..., 1] >= 0)
            & (cells[..., 1] < a.cells_y)
        )
        cx = np.clip(cells[..., 0], 0, a.cells_x - 1)
        cy = np.clip(cells[..., 1], 0, a.cells_y - 1)
        hit = inside & new[cx, cy]
        cover = np.zeros((a.cells_x, a.cells_y), dtype=np.float64)
        np.add.at(cover, (cx[hit], cy[hit]), 1.0)
        share = np.where(hit, 1.0 / np.maximum(cover[cx, cy], 1.0), 0.0).sum(axis=1)
        out[live] += self.cell_reward * share
        return out

    def _observe(self, agents: list[str] | None = None) -> dict[str, dict[str, Any]]:
        knowledge, world = self.knowledge, self.world
        assert knowledge is not None and world is not None
        names = self.agents if agents is None else agents
        step = knowledge.step
        blocked, _ = knowledge.obstacles()
        live = np.array([p.target_id not in knowledge.found_step for p in self._priors], dtype=bool)
        common = {
            "step": np.array([step], dtype=np.int64),
            "cells": knowledge.cells.copy(),
            "headings": knowledge.headings.copy(),
            "alive": knowledge.alive.astype(np.int8),
            "searched": world.log.metrics.searched.astype(np.int8),
            "no_fly": blocked.astype(np.int8),
            "priors_km": np.clip(
                self._track.predicted_km(step).reshape(-1, 2),
                0.0,
                [self.scenario.area.size_km_x, self.scenario.area.size_km_y],
            ),
            "prior_live": live.astype(np.int8),
        }
        uavs = np.array([int(a[4:]) for a in names], dtype=np.int64)
        cand = knowledge.moves(uavs)
        out = {}
        for row, agent in enumerate(names):
            obs = dict(common)
            obs["uav"] = int(uavs[row])
            obs["moves"] = cand.cells[row].copy()
            obs[self.mask_key] = (cand.pair[row] <= _FEASIBLE_PAIR).astype(np.int8)
            out[agent] = obs
        return out

    def _infos(self, snap: Snapshot, agents: list[str] | None = None) -> dict[str, dict[str, Any]]:
        info = snapshot_info(snap)
        return {a: {"snapshot": info} for a in (self.agents if agents is None else agents)}


def parallel_env(scenario: str | Scenario = "paper", **kwargs: Any) -> SearchEnv:
    """PettingZoo's usual constructor name for the environment (`SearchEnv`'s arguments)."""
    return SearchEnv(scenario, **kwargs)

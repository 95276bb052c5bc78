"""The mission as a PettingZoo ParallelEnv: the API and seed tests, the classical planners as
policies equal the simulator, and the environment's own rules (moves, rewards, failures)."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from gcs.env import PlannerPolicy, SearchEnv, fly, parallel_env
from gcs.env.search import move_preferences, snapshot_info, snapshot_of
from gcs.sim import simulate
from protocol.states import Planner
from scenarios import load_scenario
from vehicles.airframe import TURNS


@pytest.mark.parametrize("action_type", ["move", "ranking"])
def test_pettingzoos_parallel_api_test_passes(action_type: str) -> None:
    s = load_scenario("paper", steps=40, failures=[(3, 12)])  # agents terminate and truncate
    parallel_api_test(SearchEnv(s, action_type=action_type), num_cycles=100)


def test_pettingzoos_seed_test_passes() -> None:
    parallel_seed_test(lambda: parallel_env(load_scenario("paper", steps=30)), num_cycles=40)


@pytest.mark.parametrize(
    ("planner", "seed", "steps"),
    [(Planner.IAPF, 3, 250), (Planner.IAPF, 8, 120), (Planner.HAPF_ACO, 2, 80)],
)
def test_a_planner_as_a_ranking_policy_flies_the_simulators_run(
    planner: Planner, seed: int, steps: int
) -> None:
    s = load_scenario("paper", steps=steps)
    env = SearchEnv(s, action_type="ranking")
    fly(env, PlannerPolicy(env, planner, seed), seed)
    assert env.result(planner).summary() == simulate(s, planner, seed).summary()


def test_the_iapf_as_a_ranking_policy_equals_the_simulator_with_failures() -> None:
    s = load_scenario("paper", steps=150, failures=[(4, 100)])
    env = SearchEnv(s, action_type="ranking")
    fly(env, PlannerPolicy(env, Planner.IAPF, 5), 5)
    flown, simulated = env.result(Planner.IAPF), simulate(s, Planner.IAPF, 5)
    assert flown.summary() == simulated.summary() and len(flown.failures) == 4


def test_the_best_move_only_gives_a_valid_run_of_its_own() -> None:
    """`move` actions: C_c falls back to the nearest turn; the run keeps every constraint."""
    s = load_scenario("paper", steps=120)
    env = SearchEnv(s, action_type="move")
    fly(env, PlannerPolicy(env, Planner.IAPF, 1), 1)
    r = env.result(Planner.IAPF)
    assert r.shared_cells == 0 and r.threat_violations_known == 0
    assert r.curves.targets_found[-1] >= 10


def test_a_move_is_the_one_asked_for_when_it_is_free() -> None:
    s = load_scenario("paper", steps=5)
    env = SearchEnv(s)
    obs, _ = env.reset(seed=0)
    start = {a: o["cells"][o["uav"]].copy() for a, o in obs.items()}
    asked = {a: (1 if i % 2 else 2) for i, a in enumerate(env.agents)}  # left, right, ...
    obs, *_ = env.step(asked)
    for a, o in obs.items():
        moved = o["cells"][o["uav"]] - start[a]
        heading = o["headings"][o["uav"]]
        assert heading == (2 + TURNS[asked[a]]) % 8  # started heading north
        assert abs(moved).max() == 1
    with pytest.raises(ValueError, match=r"index 0\.\.7"):
        env.step(dict.fromkeys(env.agents, 9))
    ranked = SearchEnv(s, action_type="ranking")
    ranked.reset(seed=0)
    with pytest.raises(ValueError, match="8 preferences"):
        ranked.step({a: [0.0, 1.0] for a in ranked.agents})
    with pytest.raises(ValueError, match="finite preferences"):
        ranked.step({a: [np.nan] * 8 for a in ranked.agents})


def test_move_preferences_rank_the_other_moves_by_how_far_they_turn() -> None:
    p = move_preferences(np.array([0, 2]))
    assert p[0, 0] == 0 and p[0, 1] < p[0, 3] < p[0, 5] < p[0, 7]  # straight, then +-45, ...
    assert p[0, 1] < p[0, 2]  # a tie is broken in TURNS order: left first
    assert np.argsort(p[1])[:3].tolist() == [2, 0, 4]  # right 45: straight, then right 90


def test_rewards_add_up_to_the_targets_found_and_the_cells_sensed() -> None:
    s = load_scenario("paper", steps=60)
    env = SearchEnv(s, target_reward=1.0, cell_reward=0.0)
    targets = fly(env, PlannerPolicy(env, Planner.IAPF, 4), 4)
    r = env.result()
    assert targets == pytest.approx(r.curves.targets_found[-1] - r.curves.targets_found[0])
    env = SearchEnv(s, target_reward=0.0, cell_reward=1.0)
    cells = fly(env, PlannerPolicy(env, Planner.IAPF, 4), 4)
    sensed = env.result().curves.coverage
    n_cells = s.area.cells_x * s.area.cells_y
    assert cells == pytest.approx((sensed[-1] - sensed[0]) * n_cells)


def test_failed_uavs_terminate_and_the_rest_truncate_at_the_last_step() -> None:
    s = load_scenario("paper", steps=20, failures=[(3, 7)])
    env = SearchEnv(s)
    env.reset(seed=11)
    ended: dict[str, tuple[int, bool, bool]] = {}
    for k in range(1, 21):
        _, _, term, trunc, _ = env.step(dict.fromkeys(env.agents, 0))
        for a in term:
            if term[a] or trunc[a]:
                ended[a] = (k, term[a], trunc[a])
    assert not env.agents and len(ended) == 10
    assert sorted(k for k, t, _ in ended.values() if t) == [7, 7, 7]
    assert all(k == 20 for k, t, tr in ended.values() if tr)
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_seeding_is_gymnasiums() -> None:
    env = SearchEnv(load_scenario("paper", steps=3))
    env.reset(seed=7)
    assert env.seed == 7
    env.reset()
    first = env.seed
    env.reset(seed=7)
    env.reset()
    assert env.seed == first != 7  # the seeded generator draws the next run's seed
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)


def test_observations_are_the_relays_and_the_action_mask() -> None:
    s = load_scenario("paper", steps=10)
    env = SearchEnv(s)
    obs, infos = env.reset(seed=2)
    space = env.observation_space("uav_0")
    o = obs["uav_3"]
    assert space.contains(o) and o["uav"] == 3
    assert o["action_mask"].tolist() == [1, 1, 1, 0, 0, 0, 0, 0]  # heading north, mid-edge
    assert int(o["searched"].sum()) == round(env.result().curves.coverage[0] * 10_000)
    snap = snapshot_of(infos["uav_3"]["snapshot"])
    assert snap.step == 0 and np.array_equal(snap.cells, o["cells"])
    again = snapshot_info(snap)
    assert again["found"] == infos["uav_3"]["snapshot"]["found"]


def test_the_policy_refuses_a_planner_that_needs_a_cloud_server() -> None:
    env = SearchEnv(load_scenario("paper", steps=3))
    with pytest.raises(ValueError, match="cloud server"):
        PlannerPolicy(env, Planner.HL_APF)
    with pytest.raises(ValueError, match="action_type"):
        SearchEnv(load_scenario("paper", steps=3), action_type="teleport")  # type: ignore[arg-type]

"""The horizon planner onboard: the compiled path search against a brute force, the belief
against the target motion it models, and a UAV deciding alone as in the batch."""

from __future__ import annotations

import math

import numpy as np
import pytest
from replay import run_snapshot

from protocol.states import Planner
from scenarios import Scenario, load_scenario
from scenarios.grid import _disc_offsets
from scenarios.model import ThreatSpec
from scenarios.priors import TargetPrior, scenario_priors
from scenarios.truth import draw_motion, target_tracks
from vehicles import _horizon
from vehicles.airframe import DIRECTIONS, TURNS, viability_kernel
from vehicles.horizon import WORST_PREFERENCE, HorizonPlanner, SearchBelief, prior_diffusion
from vehicles.iapf import Mode
from vehicles.knowledge import NO_GOAL, Snapshot, SwarmKnowledge
from vehicles.step import onboard_step, share

# -- the compiled search -------------------------------------------------------------


def brute_scores(
    value: np.ndarray,
    blocked: np.ndarray,
    viable: np.ndarray,
    disc: np.ndarray,
    cell: tuple[int, int],
    heading: int,
    *,
    depth: int,
    gamma: float,
    goal: tuple[float, float] | None,
    goal_gain: float,
    claimed: set[tuple[int, int]],
    claim_factor: float,
) -> list[float]:
    """The best path score of each first move, by enumerating every path (the kernel's rules)."""
    nx, ny = value.shape

    def cell_value(c: tuple[int, int]) -> float:
        v = float(value[c])
        return v * claim_factor if c in claimed else v

    def disc_at(x: int, y: int) -> set[tuple[int, int]]:
        return {
            (x + int(dx), y + int(dy)) for dx, dy in disc if 0 <= x + dx < nx and 0 <= y + dy < ny
        }

    def goal_term(x: int, y: int) -> float:
        if goal is None:
            return 0.0
        d0 = math.hypot(cell[0] + 0.5 - goal[0], cell[1] + 0.5 - goal[1])
        return goal_gain * (d0 - math.hypot(x + 0.5 - goal[0], y + 0.5 - goal[1]))

    def best(x: int, y: int, h: int, t: int, seen: set[tuple[int, int]]) -> float:
        if t == depth:
            return goal_term(x, y)
        options = []
        for turn in (0, 1, -1):
            nh = (h + turn) % 8
            x2, y2 = x + int(DIRECTIONS[nh, 0]), y + int(DIRECTIONS[nh, 1])
            if not (0 <= x2 < nx and 0 <= y2 < ny) or blocked[x2, y2] or not viable[nh, x2, y2]:
                continue
            new = disc_at(x2, y2) - seen
            gain = gamma**t * sum(cell_value(c) for c in new)
            options.append(gain + best(x2, y2, nh, t + 1, seen | new))
        return max(options) if options else goal_term(x, y)

    out = []
    for j in range(8):
        turn = int(TURNS[j])
        nh = (heading + turn) % 8
        x, y = cell[0] + int(DIRECTIONS[nh, 0]), cell[1] + int(DIRECTIONS[nh, 1])
        if abs(turn) > 1 or not (0 <= x < nx and 0 <= y < ny) or blocked[x, y]:
            out.append(-math.inf)
            continue
        first = disc_at(x, y)
        gain = sum(cell_value(c) for c in first)
        out.append(gain + best(x, y, nh, 1, first))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_compiled_search_equals_a_brute_force(seed: int) -> None:
    gen = np.random.default_rng(seed)
    nx = ny = 16
    value = np.ascontiguousarray(gen.random((nx, ny)) * (gen.random((nx, ny)) < 0.6))
    blocked = np.zeros((nx, ny), dtype=bool)
    blocked[9:12, 6:9] = True  # a small threat
    viable = viability_kernel_for(blocked)
    disc = np.ascontiguousarray(_disc_offsets(2.0, 1.0, 1.0))
    cells = np.array([[7, 4], [3, 12], [8, 6], [14, 1]], dtype=np.int64)
    headings = np.array([2, 7, 1, 4], dtype=np.int64)
    alive = np.array([1, 1, 0, 1], dtype=np.uint8)  # UAV 2 is dead: it claims nothing
    goals = np.array([[np.nan, np.nan], [12.5, 2.5], [np.nan, np.nan], [2.5, 9.5]])
    depth, gamma, claim_steps, claim_factor, goal_gain = 4, 0.8, 2, 0.4, 1.5
    chain = np.array([0, 1, 3], dtype=np.int64)
    out = np.empty((3, 8))
    mark = np.zeros((nx, ny), dtype=np.int64)
    claimed_grid = np.zeros((nx, ny), dtype=np.uint8)
    _horizon.horizon_scores(
        chain, cells, headings, alive, value, blocked.view(np.uint8), viable.view(np.uint8),
        disc, depth, gamma, 1, np.ascontiguousarray(goals[chain]), goal_gain, 1.0,
        claim_steps, claim_factor, 100.0, mark, claimed_grid, out,
    )  # fmt: skip
    assert not mark.any() and not claimed_grid.any()  # the scratch grids are left zero
    for row, u in enumerate(chain):
        claimed: set[tuple[int, int]] = set()
        for v in range(cells.shape[0]):
            if v == u or not alive[v]:
                continue
            for t in range(1, claim_steps + 1):
                x = cells[v, 0] + t * DIRECTIONS[headings[v], 0]
                y = cells[v, 1] + t * DIRECTIONS[headings[v], 1]
                claimed |= {
                    (int(x + dx), int(y + dy))
                    for dx, dy in disc
                    if 0 <= x + dx < nx and 0 <= y + dy < ny
                }
        goal = None if np.isnan(goals[u, 0]) else (goals[u, 0], goals[u, 1])
        want = brute_scores(
            value, blocked, viable, disc, (int(cells[u, 0]), int(cells[u, 1])), int(headings[u]),
            depth=depth, gamma=gamma, goal=goal, goal_gain=goal_gain, claimed=claimed,
            claim_factor=claim_factor,
        )  # fmt: skip
        assert out[row] == pytest.approx(want, rel=1e-12, abs=1e-12)
        assert np.isinf(out[row, 3:]).all()  # beyond the turn limit no path starts


def viability_kernel_for(blocked: np.ndarray) -> np.ndarray:
    from scenarios.model import Area

    area = Area(size_km_x=blocked.shape[0], size_km_y=blocked.shape[1], cells_x=blocked.shape[0],
                cells_y=blocked.shape[1])  # fmt: skip
    return np.ascontiguousarray(viability_kernel(area, 1, blocked))


def test_a_depth_outside_the_bounds_is_refused() -> None:
    z = np.zeros((4, 4))
    with pytest.raises(ValueError, match="depth 13"):
        _horizon.horizon_scores(
            np.zeros(1, dtype=np.int64), np.zeros((1, 2), dtype=np.int64),
            np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.uint8), z,
            np.zeros((4, 4), dtype=np.uint8), np.ones((8, 4, 4), dtype=np.uint8),
            np.zeros((1, 2), dtype=np.int64), 13, 0.9, 1, np.full((1, 2), np.nan), 1.0, 1.0,
            0, 1.0, 1.0, np.zeros((4, 4), dtype=np.int64), np.zeros((4, 4), dtype=np.uint8),
            np.zeros((1, 8)),
        )  # fmt: skip


# -- the belief ----------------------------------------------------------------------


def test_diffusion_keeps_the_mass_and_spreads_it_as_a_random_walk() -> None:
    m = np.zeros((41, 41))
    m[20, 20] = 1.0
    tmp = np.empty_like(m)
    share, steps = 0.3, 60
    for _ in range(steps):
        _horizon.diffuse(m, tmp, share)
        m, tmp = tmp, m
    assert m.sum() == pytest.approx(1.0, abs=1e-12)
    xs = np.arange(41) - 20.0
    var_x = float((m.sum(axis=1) * xs**2).sum())
    assert var_x == pytest.approx(steps * share / 2.0, rel=0.02)  # away from the borders
    edge = np.zeros((3, 3))
    edge[0, 0] = 1.0
    out = np.empty_like(edge)
    _horizon.diffuse(edge, out, 1.0)
    assert out.sum() == pytest.approx(1.0)  # nothing leaves at a border or a corner


def test_prior_diffusion_follows_the_scenarios_motion_model(paper: Scenario) -> None:
    def prior(speed: float | None) -> TargetPrior:
        return TargetPrior(target_id=1, position_km=(50, 50), speed_m_s=speed, heading_rad=None,
                           value=1.0)  # fmt: skip

    assert prior_diffusion(paper, prior(30.0)) == pytest.approx(0.3**2)
    rms = math.sqrt((0.5**3 - 0.1**3) / (3 * 0.4))  # speeds uniform in 10..50 m/s
    assert prior_diffusion(paper, prior(None)) == pytest.approx(rms**2)
    half = load_scenario("paper", overrides=["target_motion.heading_redraw_probability=0.5"])
    assert prior_diffusion(half, prior(30.0)) == pytest.approx(0.09 * 1.5 / 0.5)
    straight = load_scenario("paper", overrides=["target_motion.heading_model=fixed"])
    assert prior_diffusion(straight, prior(30.0)) == 1.0


def test_the_belief_spreads_a_prior_as_the_true_targets_spread(paper: Scenario) -> None:
    """Targets 5-8 (known speed, random walk): the belief's variance after 100 steps against
    the variance of the true walks over 300 seeds."""
    steps = 100
    walkers = [t for t in paper.targets if t.known == frozenset({"position", "speed"})]
    index = [paper.targets.index(t) for t in walkers]
    moved = np.array(
        [target_tracks(paper, draw_motion(paper, seed))[steps, index] for seed in range(300)]
    )  # (seeds, walkers, 2)
    belief = SearchBelief(paper, scenario_priors(paper))
    k = SwarmKnowledge(paper, 1, scenario_priors(paper))
    for step in range(steps + 1):
        k.absorb(empty_snapshot(step))
        belief.update(k, np.zeros(0, dtype=np.int64))  # nobody looks: the priors only spread
    xs = (np.arange(paper.area.cells_x) + 0.5) * paper.area.cell_km_x
    for w, t in enumerate(walkers):
        p = next(i for i, q in enumerate(belief.priors) if q.target_id == t.id)
        m = belief.prior_mass[p]
        assert m.sum() == pytest.approx(1.0, abs=1e-9)
        mean_x = float((m.sum(axis=1) * xs).sum())
        var_model = float((m.sum(axis=1) * (xs - mean_x) ** 2).sum())
        var_true = float(moved[:, w, 0].var())
        assert var_model == pytest.approx(var_true, rel=0.25), t.id


def empty_snapshot(step: int, cells: list[tuple[int, int]] | None = None, **kw: object) -> Snapshot:
    c = np.array(cells or [(0, 0)], dtype=np.int64)
    n = c.shape[0]
    return Snapshot(
        step=step,
        cells=c,
        headings=np.full(n, 2, dtype=np.int64),
        alive=np.ones(n, dtype=bool),
        goal_cells=np.full((n, 2), NO_GOAL, dtype=np.int64),
        **kw,  # type: ignore[arg-type]
    )


def test_looking_removes_probability_and_a_detection_removes_the_prior(paper: Scenario) -> None:
    priors = scenario_priors(paper)
    belief = SearchBelief(paper, priors)
    k = SwarmKnowledge(paper, 1, priors)
    first = priors[0]  # target 1 at (80, 70), position only
    cell = (int(first.position_km[0]), int(first.position_km[1]))
    k.absorb(empty_snapshot(0, [cell]))
    belief.update(k, np.array([0]))
    assert belief.prior_mass[0].sum() < 1e-4  # the disc held nearly all of the narrow prior
    assert belief.searched[cell] and belief.value[cell] == 0.0
    assert belief.value[10, 50] == paper.horizon.cell_value  # never searched, no prior near
    k.absorb(empty_snapshot(1, [(5, 5)], found=(priors[1].target_id,)))
    belief.update(k, np.array([0]))
    assert belief.prior_mass[1].sum() == 0.0  # found: gone for good
    c2 = (int(priors[1].position_km[0]), int(priors[1].position_km[1]))
    assert belief.value[c2] == paper.horizon.cell_value


def test_a_dead_reckoned_prior_moves_and_looking_at_it_uses_it_up(paper: Scenario) -> None:
    priors = scenario_priors(paper)
    belief = SearchBelief(paper, priors)
    k = SwarmKnowledge(paper, 1, priors)
    i = next(j for j, p in enumerate(priors) if p.heading_rad is not None)  # target 9
    for step in range(21):
        k.absorb(empty_snapshot(step, [(99, 99)]))
        belief.update(k, np.array([0]))
    m = belief.prior_mass[i]
    peak = np.unravel_index(np.argmax(m), m.shape)
    x, y = k._priors.predicted_km(20)[i]
    assert abs(peak[0] + 0.5 - x) <= 1 and abs(peak[1] + 0.5 - y) <= 1  # on its dead reckoning
    assert m.sum() == pytest.approx(1.0)
    k.absorb(empty_snapshot(21, [(int(peak[0]), int(peak[1]))]))
    belief.update(k, np.array([0]))
    assert belief._survival[i] < 0.05  # looked at where it had to be, in vain
    assert belief.prior_mass[i].sum() < 0.05


def test_known_threats_count_as_searched(paper: Scenario) -> None:
    belief = SearchBelief(paper, ())
    k = SwarmKnowledge(paper, 1, ())
    threat = ThreatSpec(id=3, centre_km=(60.0, 30.0), radius_km=6.0)
    k.absorb(empty_snapshot(0, [(99, 99)], threats=(threat,)))
    belief.update(k, np.array([0]))
    assert belief.threat_cells[60, 30] and belief.value[60, 30] == 0.0
    with pytest.raises(ValueError, match="snapshot 0 after 0"):
        belief.update(k, np.array([0]))


# -- the planner -------------------------------------------------------------------------


def test_rank_prefers_the_best_path_and_reports_it_as_the_idle_state(paper: Scenario) -> None:
    k = SwarmKnowledge(paper, 1, ())
    planner = HorizonPlanner(paper)
    k.absorb(empty_snapshot(0, [(50, 50)]))
    share(k, planner, k_snapshot(k))
    r = planner.rank(k, np.array([0]), np.full((1, 2), np.nan))
    scores = planner.scores(k, np.array([0]), np.full((1, 2), np.nan))
    best = int(np.argmax(scores[0]))
    assert r.preference[0, best] == 0.0 and r.field_magnitude[0] == scores[0, best]
    assert (r.preference[0, 3:] == WORST_PREFERENCE).all() and r.mode[0] == Mode.FIELD
    goal = np.array([[90.5, 50.5]])  # due east of a UAV heading north
    g = planner.rank(k, np.array([0]), goal)
    assert g.mode[0] == Mode.CS
    gained = planner.scores(k, np.array([0]), goal)[0, :3] - scores[0, :3]
    assert gained[2] > gained[0] > gained[1]  # right (north-east), straight, left


def k_snapshot(k: SwarmKnowledge) -> Snapshot:
    """A second snapshot of a knowledge that holds step 0: the same swarm, one step on."""
    return Snapshot(
        step=k.step + 1,
        cells=k.cells.copy(),
        headings=k.headings.copy(),
        alive=k.alive.copy(),
        goal_cells=k.goal_cells.copy(),
    )


def test_rank_needs_the_belief_of_the_current_snapshot(paper: Scenario) -> None:
    k = SwarmKnowledge(paper, 1, ())
    k.absorb(empty_snapshot(0))
    with pytest.raises(RuntimeError, match="after_sensing"):
        HorizonPlanner(paper).rank(k, np.array([0]), np.full((1, 2), np.nan))


@pytest.mark.parametrize(("n", "seed"), [(10, 4), (20, 1)])
def test_one_uav_alone_equals_the_batch(n: int, seed: int) -> None:
    """Snapshots of a whole run: each UAV decided alone, as a vehicle decides, moves as in the
    simulator's batch, and the replayed batch is the run."""
    from gcs.sim import simulate

    s = load_scenario("paper", uavs=n)
    run = simulate(s, Planner.HORIZON, seed)
    assert run.assignments  # the matching sent goals, which the replay relays
    planner = HorizonPlanner(s)
    k = SwarmKnowledge(s, n, scenario_priors(s))
    goals = run.goal_cells()
    checked = 0
    for step in range(s.steps):
        share(k, planner, run_snapshot(run, step, goals))
        live = np.flatnonzero(run.uav_alive[step])
        batch = onboard_step(k, planner, live)
        assert np.array_equal(batch.cells, run.uav_cells[step + 1][live])
        if step % 40:
            continue
        for row, u in enumerate(live):
            alone = onboard_step(k, planner, np.array([u]))
            assert np.array_equal(alone.cells[0], batch.cells[row])
            assert alone.field_magnitude[0] == batch.field_magnitude[row]  # bit for bit
            checked += 1
    assert checked >= 6 * n


def test_same_seed_same_run_and_every_search_move_kept_the_constraints() -> None:
    from gcs.sim import simulate

    s = load_scenario("paper", steps=120)
    a, b = simulate(s, Planner.HORIZON, 9), simulate(s, Planner.HORIZON, 9)
    assert a.summary() == b.summary()
    assert a.threat_violations_known == 0 and a.shared_cells == 0
    assert a.summary() != simulate(s, Planner.HORIZON, 10).summary()

"""The in-process simulator: world, onboard planners and cloud server in one loop.

One iteration k = 1..steps, from the snapshot of iteration k-1:

1. UAVs scheduled to fail at k are disabled (Sect. 3.5);
2. onboard: `vehicles.step.onboard_step` for every live UAV at once (release
   check, eq. 14 or 15, C_c resolved among the moves), and they move;
3. the targets advance to iteration k and every live UAV senses (targets and
   threats within R);
4. the reports go to the ground station's `MissionLog` (detections, threats,
   metrics, the cloud server's assignments), and the snapshot of k (positions,
   goals, detections, threats) goes back into the swarm's knowledge
   (`vehicles.step.share`), as the ground station relays it over MAVLink.

Iteration 0 is steps 3-4 at the start positions. A networked run (`gcs serve`
with `vehicles spawn`) calls the same `onboard_step` and `share` on each vehicle
and the same `MissionLog` on the ground station, so both give the same run for
a seed.
"""

from __future__ import annotations

import time

import numpy as np
import numpy.typing as npt

from gcs.mission import MissionLog, Sighting, StepHook, StepReports, ThreatSighting
from gcs.result import RunResult
from protocol.states import PLANNER_NAMES, AssignmentState
from scenarios.failures import failure_schedule
from scenarios.model import Scenario
from scenarios.priors import scenario_priors
from scenarios.schema import START_HEADING, start_cells
from scenarios.truth import draw_motion, target_tracks
from vehicles.knowledge import Snapshot, SwarmKnowledge, sensed_threat
from vehicles.planner import make_planner
from vehicles.sensor import MockSensor
from vehicles.step import onboard_step, share

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
PLANNERS: tuple[str, ...] = tuple(PLANNER_NAMES)
"""Planner names of `--planner`: iapf, hl-apf, hapf-aco."""


def simulate(
    scenario: Scenario, planner: str, seed: int, *, on_step: StepHook | None = None
) -> RunResult:
    """Run one mission in process and return its full record; `on_step` sees every step."""
    t0 = time.perf_counter()
    n = scenario.uavs.count
    if planner not in PLANNER_NAMES:
        raise ValueError(f"unknown planner {planner!r} (choose from {', '.join(PLANNERS)})")
    onboard = make_planner(PLANNER_NAMES[planner], scenario, seed)
    motion = draw_motion(scenario, seed)
    truth_km = target_tracks(scenario, motion)
    sensor = MockSensor(scenario, truth_km)
    knowledge = SwarmKnowledge(scenario, n, scenario_priors(scenario))
    log = MissionLog(scenario, planner, seed)
    fails = failure_schedule(scenario, seed)
    target_index = {int(t): i for i, t in enumerate(sensor.target_ids)}
    threat_index = {int(t): i for i, t in enumerate(sensor.threat_ids)}

    cells = np.array(start_cells(scenario), dtype=np.int64).reshape(n, 2)
    headings = np.full(n, START_HEADING[scenario.uavs.start_edge], dtype=np.int64)
    alive = np.ones(n, dtype=bool)
    field_mag = np.zeros(n)
    tiers = np.full(n, -1, dtype=np.int64)
    states = np.zeros(n, dtype=np.int64)
    target_known = np.zeros(len(target_index), dtype=bool)
    threat_known = np.zeros(len(threat_index), dtype=bool)
    all_idx = np.arange(n, dtype=np.int64)

    for step in range(scenario.steps + 1):
        states[:] = AssignmentState.NONE
        if step > 0:
            for u in fails.get(step, []):
                alive[u] = False
            live_idx = all_idx[alive]
            if live_idx.size:
                decided = onboard_step(knowledge, onboard, live_idx)
                cells[live_idx] = decided.cells
                headings[live_idx] = decided.headings
                field_mag[live_idx] = decided.field_magnitude
                tiers[live_idx] = decided.tier
                states[live_idx] = decided.assignment_state
        live_idx = all_idx[alive]
        sensed = sensor.sense(step, live_idx, cells, target_known, threat_known)
        reports = StepReports(
            cells=cells,
            headings=headings,
            alive=alive,
            field_magnitude=field_mag,
            assignment_state=states,
            move_tier=tiers,
            targets=tuple(
                Sighting(
                    uav=int(live_idx[row]),
                    target_id=int(sensor.target_ids[t]),
                    position_km=(float(truth_km[step, t, 0]), float(truth_km[step, t, 1])),
                )
                for row, t in sensed.targets
            ),
            threats=tuple(
                ThreatSighting(uav=int(live_idx[row]), threat=scenario.threats[m])
                for row, m in sensed.threats
            ),
        )
        log.record_step(step, reports)
        if on_step is not None:
            on_step(step, log, reports)
        snapshot = Snapshot(
            step=step,
            cells=cells,
            headings=headings,
            alive=alive,
            goal_cells=log.goal_cells(),
            found=tuple(s.target_id for s in reports.targets),
            threats=tuple(
                sensed_threat(h.threat.id, h.threat.centre_km, h.threat.radius_km)
                for h in reports.threats
            ),
        )
        share(knowledge, onboard, snapshot)
        for t in snapshot.found:
            target_known[target_index[t]] = True
        for h in snapshot.threats:
            threat_known[threat_index[h.id]] = True

    return log.result(truth_km, time.perf_counter() - t0)

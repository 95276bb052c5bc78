"""The in-process simulator: world, onboard planners and cloud server in one loop.

One iteration k = 1..steps, from the snapshot of iteration k-1:

1. UAVs scheduled to fail at k are disabled (Sect. 3.5); UAVs whose outage
   ends at k fly again and those whose outage starts at k are out (`outages:`);
2. onboard: `vehicles.step.onboard_step` for every live UAV at once (release
   check, eq. 14 or 15, C_c resolved among the moves), and they move;
3. the targets advance to iteration k and every live UAV senses (targets and
   threats within R);
4. the reports go to the ground station's `MissionLog` (detections, threats,
   metrics, the cloud server's assignments), and the snapshot of k (positions,
   goals, detections, threats) goes back into the swarm's knowledge
   (`vehicles.step.share`), as the ground station relays it over MAVLink; a
   UAV whose outage ends at k + 1 is alive in it, at its last cell (the swarm
   decides k + 1 knowing it is back, docs/model.md "Outages and rejoins").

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
from protocol.states import PLANNER_NAMES, AssignmentState, Planner
from scenarios.failures import OutageSchedule, failure_schedule
from scenarios.grid import sensed_threat
from scenarios.model import Scenario
from scenarios.priors import scenario_priors
from scenarios.schema import START_HEADING, start_cells
from scenarios.truth import draw_motion, target_tracks
from vehicles.knowledge import Snapshot, SwarmKnowledge
from vehicles.planner import make_planner
from vehicles.sensor import MockSensor, Sensed
from vehicles.step import StepResult, onboard_step, share

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
_NONE = int(AssignmentState.NONE)
"""Every UAV's state at the start of a step (an int: filling with the enum is slower)."""
PLANNERS: tuple[str, ...] = tuple(PLANNER_NAMES)
"""Planner names of `--planner`: iapf, hl-apf, hapf-aco, horizon."""


class World:
    """The simulated world of one run: truth, sensor, the UAVs' state and the ground station's log.

    What the simulator's loop does around the onboard decisions, in the order of
    the module docstring: `fail` (step 1), `move` (the end of step 2, given the
    decisions), `report` (steps 3 and 4: sense, record, and the snapshot to share).
    `simulate` drives it with `vehicles.step.onboard_step`; the PettingZoo
    environment (`gcs.env`) with its agents' actions.
    """

    def __init__(
        self, scenario: Scenario, planner: Planner, seed: int, *, on_step: StepHook | None = None
    ) -> None:
        n = scenario.uavs.count
        self.scenario = scenario
        self.on_step = on_step
        """Called right after each step is recorded (`gcs simulate --web`)."""
        self.truth_km = target_tracks(scenario, draw_motion(scenario, seed))
        """(steps + 1, T, 2) the targets' true positions (the sensor's and the records')."""
        self.sensor = MockSensor(scenario, self.truth_km)
        self.log = MissionLog(scenario, planner, seed)
        """The ground station's records and cloud server."""
        self.failures = failure_schedule(scenario, seed)
        """Step -> the UAVs that fail then."""
        self.outages = OutageSchedule.of(scenario)
        """The scenario's outages: who is out, and back, from which step."""
        self.failed = np.zeros(n, dtype=bool)
        """(N,) failed for good (a UAV that failed while out stays down)."""
        self.target_index = {int(t): i for i, t in enumerate(self.sensor.target_ids)}
        self.threat_index = {int(t): i for i, t in enumerate(self.sensor.threat_ids)}
        self.cells = np.array(start_cells(scenario), dtype=np.int64).reshape(n, 2)
        """(N, 2) every UAV's cell."""
        self.headings = np.full(n, START_HEADING[scenario.uavs.start_edge], dtype=np.int64)
        """(N,) every UAV's heading index."""
        self.alive = np.ones(n, dtype=bool)
        """(N,) alive flags (changed by `fail` only)."""
        self._live: IntArray | None = None
        self.field_magnitude = np.zeros(n)
        self.tiers = np.full(n, -1, dtype=np.int64)
        self.states = np.zeros(n, dtype=np.int64)
        self.target_known = np.zeros(len(self.target_index), dtype=bool)
        self.threat_known = np.zeros(len(self.threat_index), dtype=bool)

    def live(self) -> IntArray:
        """Indices of the live UAVs, ascending (read-only, kept until `fail` changes them)."""
        if self._live is None:
            self._live = self.alive.nonzero()[0].astype(np.int64, copy=False)
            self._live.setflags(write=False)
        return self._live

    def fail(self, step: int) -> None:
        """Bring back the UAVs whose outage ends at `step`, disable those scheduled to fail
        then and those whose outage starts then; every UAV's state starts at NONE."""
        self.states.fill(_NONE)
        for u in self.outages.back.get(step, []):
            self.alive[u] = not self.failed[u]
            self._live = None
        for u in self.failures.get(step, []):
            self.alive[u] = False
            self.failed[u] = True
            self._live = None
        for u in self.outages.out.get(step, []):
            self.alive[u] = False
            self._live = None

    def move(self, decided: StepResult) -> None:
        """The decided UAVs move (`vehicles.step.onboard_step`'s result, or the same rows)."""
        u: IntArray | slice = decided.uavs
        if decided.uavs.shape[0] == self.alive.shape[0]:  # every UAV, in order
            u = slice(None)
        self.cells[u] = decided.cells
        self.headings[u] = decided.headings
        self.field_magnitude[u] = decided.field_magnitude
        self.tiers[u] = decided.tier
        self.states[u] = decided.assignment_state

    def report(self, step: int) -> Snapshot:
        """The live UAVs sense, the ground station records the step; the snapshot to share."""
        live_idx = self.live()
        sensed = self.sensor.sense(step, live_idx, self.cells, self.target_known, self.threat_known)
        targets, threats = self._sightings(step, live_idx, sensed)
        reports = StepReports(
            cells=self.cells,
            headings=self.headings,
            alive=self.alive,
            field_magnitude=self.field_magnitude,
            assignment_state=self.states,
            move_tier=self.tiers,
            targets=targets,
            threats=threats,
        )
        self.log.record_step(step, reports)
        if self.on_step is not None:
            self.on_step(step, self.log, reports)
        seen_alive = self.alive
        returning = [u for u in self.outages.back.get(step + 1, []) if not self.failed[u]]
        if returning:  # back at the next iteration: the swarm decides it knowing so
            seen_alive = self.alive.copy()
            seen_alive[returning] = True
        snapshot = Snapshot(
            step=step,
            cells=self.cells,
            headings=self.headings,
            alive=seen_alive,
            goal_cells=self.log.goal_cells(),
        )
        if targets:
            snapshot.found = tuple(s.target_id for s in targets)
            for t in snapshot.found:
                self.target_known[self.target_index[t]] = True
        if threats:
            snapshot.threats = tuple(
                sensed_threat(h.threat.id, h.threat.centre_km, h.threat.radius_km) for h in threats
            )
            for h in snapshot.threats:
                self.threat_known[self.threat_index[h.id]] = True
        return snapshot

    def _sightings(
        self, step: int, live_idx: IntArray, sensed: Sensed
    ) -> tuple[tuple[Sighting, ...], tuple[ThreatSighting, ...]]:
        """What the live UAVs `live_idx` sensed at `step`, as the reports carry it."""
        targets: tuple[Sighting, ...] = ()
        threats: tuple[ThreatSighting, ...] = ()
        if sensed.targets.shape[0]:
            truth_km = self.truth_km
            targets = tuple(
                Sighting(
                    uav=int(live_idx[row]),
                    target_id=int(self.sensor.target_ids[t]),
                    position_km=(float(truth_km[step, t, 0]), float(truth_km[step, t, 1])),
                )
                for row, t in sensed.targets
            )
        if sensed.threats.shape[0]:
            threats = tuple(
                ThreatSighting(uav=int(live_idx[row]), threat=self.scenario.threats[m])
                for row, m in sensed.threats
            )
        return targets, threats

    def result(self, wall_time_s: float) -> RunResult:
        """The run's record."""
        return self.log.result(self.truth_km, wall_time_s)


def simulate(
    scenario: Scenario, planner: Planner, seed: int, *, on_step: StepHook | None = None
) -> RunResult:
    """Run one mission in process and return its full record; `on_step` sees every step."""
    t0 = time.perf_counter()
    onboard = make_planner(planner, scenario, seed)
    knowledge = SwarmKnowledge(scenario, scenario.uavs.count, scenario_priors(scenario))
    world = World(scenario, planner, seed, on_step=on_step)
    for step in range(scenario.steps + 1):
        if step > 0:
            world.fail(step)
            live_idx = world.live()
            if live_idx.size:
                world.move(onboard_step(knowledge, onboard, live_idx))
        share(knowledge, onboard, world.report(step))
    return world.result(time.perf_counter() - t0)

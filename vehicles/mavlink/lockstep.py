"""The onboard planner of a networked mission, in lockstep with the ground station.

Charter (docs/lockstep.md is the contract; `vehicles.step` the one step):
`LockstepPlanner` turns the ground station's private messages into this
vehicle's reports. HLAPF_MISSION_START is checked against the vehicle's own
scenario (hash, system id, steps) and refused loudly with a STATUSTEXT; the
priors are held until complete; each HLAPF_TICK runs one step, with the same
`vehicles.step.onboard_step` the simulator calls for the whole swarm, only
when the vehicle holds exactly the relays the tick counts; a repeated tick
gets the stored report again; no step runs twice. Before running step k the
relays of step k-1 become the `Snapshot` the simulator shares
(`vehicles.step.share`).

The truth (targets' tracks from the mission's seed, the threats) is read only
to sense; the planner sees the priors, the relays and its own position.
Sans I/O: typed messages in, typed messages out.

The same steps run in a companion beside a real autopilot (`vehicles.companion`):
`StepHooks` give it the aircraft's own position when the aircraft is off the
plan and its own sensor, and ``realtime`` lets it survive a ground station
that ticks on the wall clock (catching up missed steps).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from protocol.geo import GridGeo
from protocol.messages import (
    MissionStart,
    PlannerStatus,
    PrivateMessage,
    Rejoin,
    SwarmPosition,
    TargetDetection,
    TargetPrior,
    ThreatDetection,
    Tick,
)
from protocol.states import AssignmentState
from scenarios.grid import cell_centres_km, quantize_km
from scenarios.model import Scenario
from scenarios.priors import TargetPrior as KnownPrior
from scenarios.priors import scenario_priors
from scenarios.schema import START_HEADING, start_cells
from scenarios.truth import draw_motion, target_tracks
from vehicles.knowledge import NO_GOAL, Snapshot, SwarmKnowledge, sensed_threat
from vehicles.planner import OnboardPlanner, make_planner
from vehicles.sensor import MockSensor
from vehicles.step import onboard_step, share

_log = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]

MAV_SEVERITY_ERROR = 3
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_INFO = 6

MISMATCH = "HLAPF: scenario mismatch"
"""How a refusal starts (the ground station looks for it)."""
LEFT = "HLAPF: left mission"
"""How a vehicle that gave its mission up says so (`LockstepPlanner.abandon`)."""


@dataclass(frozen=True, slots=True)
class StatusText:
    """Outgoing: a STATUSTEXT for the ground station."""

    severity: int
    text: str


Outgoing = PrivateMessage | StatusText
Cell = tuple[int, int]


class StepHooks(Protocol):
    """Where a step meets an aircraft that flies on its own (companion mode).

    The simulated vehicle needs none: its planner's cell is where the aircraft
    is. A companion beside a real autopilot (`vehicles.companion`) runs the same
    steps, but the aircraft may be off the plan, and its sensor is not the
    truth at the planned cell.
    """

    def position_fix(self, run: MissionRun, step: int) -> tuple[Cell, int] | None:
        """Where the aircraft is (cell, heading sector) when it is off the plan, else None.

        A fix replaces this step's move: the step reports that position.
        """

    def sense(
        self, run: MissionRun, step: int, knowledge: SwarmKnowledge
    ) -> tuple[list[Outgoing], list[Outgoing]]:
        """This step's target and threat detections, as `MissionRun.sense_truth` returns them."""


@dataclass
class _Relays:
    """The relays of one step, deduplicated (the ground station resends them)."""

    positions: dict[int, SwarmPosition] = field(default_factory=dict)
    targets: dict[tuple[int, int], TargetDetection] = field(default_factory=dict)
    threats: dict[tuple[int, int], ThreatDetection] = field(default_factory=dict)

    def holds_exactly(self, tick: Tick) -> bool:
        return (len(self.positions), len(self.targets), len(self.threats)) == (
            tick.position_count,
            tick.detection_count,
            tick.threat_count,
        )


class MissionRun:
    """One accepted mission on one vehicle: its knowledge, truth, steps and reports."""

    def __init__(
        self,
        *,
        scenario: Scenario,
        geo: GridGeo,
        start: MissionStart,
        sysid: int,
        source_sysid: int,
        hooks: StepHooks | None = None,
        realtime: bool = False,
    ) -> None:
        self.scenario = scenario
        self.geo = geo
        self.start = start
        self.sysid = sysid
        self.source_sysid = source_sysid
        """The ground station that started it; only its messages count."""
        self.u = sysid - start.first_sysid
        """This UAV's index in the mission."""
        self.hooks = hooks
        """Companion mode's position fix and sensor (None: the simulated vehicle's own)."""
        self.realtime = realtime
        """The ground station ticks on the wall clock: a late report of ours leaves a stale
        relay of our position (ours wins), and missed steps are caught up (`_catch_up`)."""
        self.sensor = MockSensor(
            scenario, target_tracks(scenario, draw_motion(scenario, start.seed))
        )
        """The mock sensor over the mission's truth (read only to sense)."""
        self._expected_priors = len(scenario.prior_targets)
        self._priors: dict[int, TargetPrior] = {}
        self.knowledge: SwarmKnowledge | None = None
        self.planner: OnboardPlanner | None = None
        if self._expected_priors == 0:
            self._hold_priors(())
        self.last_step = -1
        """The last step run (-1: none yet)."""
        self.abandoned: str | None = None
        """Why this vehicle gave the mission up (None: it flies it): no more steps."""
        self.rejoining: int | None = None
        """Re-admitted: the step we run with the others again; until then ticks only bring
        the relays of the steps we were out of (`on_rejoin`)."""
        self._rejoined: tuple[int, int] | None = None
        self.reports: dict[int, tuple[Outgoing, ...]] = {}
        self._relays: dict[int, _Relays] = {}
        self.centre_km: FloatArray = np.full(2, np.nan)
        """The assigned sub-area centre (eq. 14's goal); NaN without an assignment."""
        cell = start_cells(scenario)[self.u]
        self.cell: tuple[int, int] = (int(cell[0]), int(cell[1]))
        self.heading = START_HEADING[scenario.uavs.start_edge]
        self.alive = True
        self.terminate_pending = False
        self.state = AssignmentState.NONE
        self.field_magnitude = 0.0
        self.move_tier: int | None = None

    @property
    def finished(self) -> bool:
        """Every step of the mission has run."""
        return self.last_step >= self.start.steps

    @property
    def has_priors(self) -> bool:
        """All priors of the mission are held (step 0 may run)."""
        return self.knowledge is not None

    # --- input --------------------------------------------------------------------

    def on_prior(self, prior: TargetPrior) -> list[Outgoing]:
        if self.knowledge is not None:
            return []
        self._priors[prior.index] = prior
        if len(self._priors) < prior.count or set(self._priors) != set(range(prior.count)):
            return []
        ordered = tuple(self._known_prior(self._priors[i]) for i in range(prior.count))
        out: list[Outgoing] = []
        if ordered != scenario_priors(self.scenario):
            # The hash matched, so the wire or a conversion differs: say so, fly the wire's.
            _log.warning("vehicle %d: received priors differ from the scenario's", self.sysid)
            out.append(StatusText(MAV_SEVERITY_WARNING, "HLAPF: priors differ from scenario"))
        self._hold_priors(ordered)
        return out

    def _known_prior(self, prior: TargetPrior) -> KnownPrior:
        x_km, y_km = self.geo.latlon_to_km(prior.lat_deg, prior.lon_deg)
        return KnownPrior(
            target_id=prior.target_id,
            position_km=(quantize_km(x_km), quantize_km(y_km)),
            speed_m_s=prior.speed_m_s,
            heading_rad=prior.heading_rad,
            value=prior.value,
        )

    def _hold_priors(self, priors: tuple[KnownPrior, ...]) -> None:
        self.knowledge = SwarmKnowledge(self.scenario, self.start.uav_count, priors)
        self.planner = make_planner(self.start.planner, self.scenario, self.start.seed)

    def on_relay(self, relay: SwarmPosition | TargetDetection | ThreatDetection) -> None:
        if relay.step < self.last_step:
            return  # a late copy of relays already used
        held = self._relays.setdefault(relay.step, _Relays())
        match relay:
            case SwarmPosition():
                held.positions[relay.vehicle_id] = relay
            case TargetDetection():
                held.targets[(relay.vehicle_id, relay.target_id)] = relay
            case ThreatDetection():
                held.threats[(relay.vehicle_id, relay.threat_id)] = relay

    def on_tick(self, tick: Tick) -> list[Outgoing]:
        k = tick.step
        if k > self.start.steps:
            return []
        if k <= self.last_step:
            return list(self.reports.get(k, ()))  # our report was lost: send it again
        rejoining = self.rejoining is not None and k <= self.rejoining
        if (k != self.last_step + 1 or self.knowledge is None) and not (
            self.realtime and not rejoining and self._catch_up(tick)
        ):
            return []
        if not self._absorb_before(tick):
            return []  # the ground station resends the relays and the tick
        if rejoining and k < (self.rejoining or 0):
            self.last_step = k  # a step we were out of: its relays are in, nothing to run
            return []
        self.rejoining = None
        report = self._run_step(k)
        self.reports[k] = report
        self.last_step = k
        return list(report)

    def _absorb_before(self, tick: Tick) -> bool:
        """The relays of the step before `tick` are in the knowledge (absorbed now if they
        are all here, exactly as the tick counts them)."""
        k, knowledge = tick.step, self.knowledge
        assert knowledge is not None
        if k == 0:
            return True
        if knowledge.step >= k - 1:  # absorbed before we were out of the mission
            self._relays.pop(k - 1, None)
            return True
        relays = self._relays.get(k - 1, _Relays())
        if knowledge.step != k - 2 or not relays.holds_exactly(tick):
            return False
        if not self._share(k - 1, relays):
            return False
        del self._relays[k - 1]
        return True

    def on_rejoin(self, rejoin: Rejoin) -> list[Outgoing]:
        """The ground station re-admits us at step `rejoin.step` (docs/lockstep.md, Rejoin).

        We were out of steps `out_step`..`step - 1`: whatever we ran of them
        (a step run before the link was lost, its report never recorded) is
        undone, and we stand where the ground station recorded us, without an
        assignment (it released it). The relays of the steps we missed follow,
        each with its tick: absorbed, not run (`on_tick`), so that our
        knowledge is the swarm's when we run `step` with the others. A resent
        REJOIN changes nothing.
        """
        if rejoin.vehicle_id != self.sysid or not self.alive or self.terminate_pending:
            return []
        key = (rejoin.out_step, rejoin.step)
        if key == self._rejoined or rejoin.step <= self.last_step:
            return []  # a resend, or a stale one
        if self.knowledge is None or self.last_step < rejoin.out_step - 1:
            _log.warning(
                "vehicle %d: re-admitted from step %d, but it ran only %d steps of the mission",
                self.sysid,
                rejoin.step,
                self.last_step + 1,
            )
            return []
        _log.warning(
            "vehicle %d: re-admitted at step %d (out from step %d)",
            self.sysid,
            rejoin.step,
            rejoin.out_step,
        )
        self._rejoined = key
        self.rejoining = rejoin.step
        self.last_step = rejoin.out_step - 1
        for k in [k for k in self.reports if k >= rejoin.out_step]:
            del self.reports[k]
        self.cell = (rejoin.cell_x, rejoin.cell_y)
        self.heading = int(rejoin.heading_sector)
        self.centre_km = np.full(2, np.nan)
        self.state = AssignmentState.NONE
        return []

    def _catch_up(self, tick: Tick) -> bool:
        """Real time: tick k came after missed steps; rejoin at k if its relays are here.

        In real time the ground station does not wait for a vehicle that missed
        a tick, so without this one lost datagram would stall the vehicle for
        the rest of the mission. The missed snapshots are filled with the
        relays held of them, their positions taken from step k-1's relays (an
        approximation of eq. (7)'s search-repulsion centres); a detection or
        threat relayed in a missed datagram stays unknown here.
        """
        k, knowledge = tick.step, self.knowledge
        latest = self._relays.get(k - 1)
        if knowledge is None or self.last_step < 0 or k <= self.last_step + 1:
            return False
        if latest is None or not latest.holds_exactly(tick):
            return False
        _log.warning(
            "vehicle %d: steps %d..%d missed, rejoining", self.sysid, self.last_step + 1, k - 1
        )
        for step in range(knowledge.step + 1, k - 1):
            held = self._relays.pop(step, _Relays())
            filled = _Relays(dict(latest.positions), held.targets, held.threats)
            if not self._share(step, filled):
                return False
        self.last_step = k - 1
        return True

    def assign(self, cell: tuple[int, int]) -> None:
        """A CS assignment: eq. (14) towards the centre of ``cell`` from the next step."""
        if self.alive:
            self.centre_km = cell_centres_km(self.scenario.area, cell)

    def terminate(self) -> None:
        """Flight termination: from the next step this UAV is reported not alive."""
        self.terminate_pending = True

    # --- the step (gcs/sim.py) -------------------------------------------------------

    def _share(self, step: int, relays: _Relays) -> bool:
        """The relays of ``step`` into the knowledge: the simulator's `Snapshot` of it."""
        knowledge = self.knowledge
        assert knowledge is not None and self.planner is not None
        n, first = self.start.uav_count, self.start.first_sysid
        if sorted(relays.positions) != list(range(first, first + n)):
            _log.warning("vehicle %d: step %d relays name other vehicles", self.sysid, step)
            return False
        order = [relays.positions[first + u] for u in range(n)]
        cells = np.array([(p.cell_x, p.cell_y) for p in order], dtype=np.int64)
        headings = np.array([int(p.heading_sector) for p in order], dtype=np.int64)
        goals = np.array(
            [p.goal_cell if p.goal_cell is not None else (NO_GOAL, NO_GOAL) for p in order],
            dtype=np.int64,
        )
        mine = order[self.u]
        if (mine.cell_x, mine.cell_y) != self.cell:
            if self.realtime:  # our report was late: the relay is where we were before
                cells[self.u], headings[self.u] = self.cell, self.heading
            else:
                _log.warning("vehicle %d: step %d relay puts it elsewhere", self.sysid, step)
        threats = {t.threat_id: t for t in relays.threats.values()}
        snapshot = Snapshot(
            step=step,
            cells=cells,
            headings=headings,
            alive=np.array([p.alive for p in order], dtype=bool),
            goal_cells=goals,
            found=tuple(sorted({t.target_id for t in relays.targets.values()})),
            threats=tuple(
                sensed_threat(
                    tid,
                    self.geo.latlon_to_km(threats[tid].lat_deg, threats[tid].lon_deg),
                    threats[tid].radius_m / 1000.0,
                )
                for tid in sorted(threats)
            ),
        )
        share(knowledge, self.planner, snapshot)
        return True

    def _run_step(self, k: int) -> tuple[Outgoing, ...]:
        knowledge = self.knowledge
        assert knowledge is not None and self.planner is not None
        self.state = AssignmentState.NONE
        if k > 0 and self.terminate_pending and self.alive:
            self.alive = False
            self.centre_km = np.full(2, np.nan)
        fix = None
        if self.alive and self.hooks is not None:
            fix = self.hooks.position_fix(self, k)
        if k > 0 and self.alive:
            decided = onboard_step(
                knowledge, self.planner, np.array([self.u]), own_goals_km=self.centre_km[None, :]
            )
            self.state = AssignmentState(int(decided.assignment_state[0]))
            if self.state >= AssignmentState.RELEASED_ARRIVED:
                self.centre_km = np.full(2, np.nan)
            if fix is None:
                self.cell = (int(decided.cells[0, 0]), int(decided.cells[0, 1]))
                self.heading = int(decided.headings[0])
                self.field_magnitude = float(decided.field_magnitude[0])
                self.move_tier = int(decided.tier[0])
        if fix is not None:  # the aircraft is off the plan: report where it is, no move
            self.cell, self.heading = fix
            self.field_magnitude, self.move_tier = 0.0, None
        targets: list[Outgoing] = []
        threats: list[Outgoing] = []
        if self.alive and self.hooks is not None:
            targets, threats = self.hooks.sense(self, k, knowledge)
        elif self.alive:
            targets, threats = self.sense_truth(k, knowledge)
        status = PlannerStatus(
            mission_id=self.start.mission_id,
            step=k,
            vehicle_id=self.sysid,
            cell_x=self.cell[0],
            cell_y=self.cell[1],
            heading_sector=self.heading,
            field_magnitude=self.field_magnitude,
            assignment_state=self.state,
            assignment_subarea=None,  # the ground station keeps the partition's books
            detection_count=len(targets),
            threat_count=len(threats),
            alive=self.alive,
            move_tier=self.move_tier,
        )
        return (*targets, *threats, status)

    def sense_truth(
        self, k: int, knowledge: SwarmKnowledge, cell: Cell | None = None
    ) -> tuple[list[Outgoing], list[Outgoing]]:
        """The mock sensor at step k in ``cell`` (default: this UAV's): targets and threats
        the knowledge does not hold yet."""
        sensor = self.sensor
        here = np.array([self.cell if cell is None else cell], dtype=np.int64)
        target_known = np.array([int(t) in knowledge.found_step for t in sensor.target_ids])
        threat_known = np.array([int(t) in knowledge.threats for t in sensor.threat_ids])
        sensed = sensor.sense(k, np.zeros(1, dtype=np.int64), here, target_known, threat_known)
        targets: list[Outgoing] = []
        for _, t in sensed.targets:
            lat, lon = self.geo.km_to_latlon(*sensor.tracks_km[k, t])
            targets.append(
                TargetDetection(
                    mission_id=self.start.mission_id,
                    step=k,
                    vehicle_id=self.sysid,
                    target_id=int(sensor.target_ids[t]),
                    lat_deg=lat,
                    lon_deg=lon,
                )
            )
        threats: list[Outgoing] = []
        for _, m in sensed.threats:
            threat = self.scenario.threats[m]
            lat, lon = self.geo.km_to_latlon(*threat.centre_km)
            threats.append(
                ThreatDetection(
                    mission_id=self.start.mission_id,
                    step=k,
                    vehicle_id=self.sysid,
                    threat_id=threat.id,
                    lat_deg=lat,
                    lon_deg=lon,
                    radius_m=threat.radius_km * 1000.0,
                )
            )
        return targets, threats


class LockstepPlanner:
    """The lockstep side of one vehicle: which mission it flies, and its refusals."""

    def __init__(
        self,
        *,
        scenario: Scenario,
        geo: GridGeo,
        sysid: int,
        scenario_digest: bytes,
        hooks: StepHooks | None = None,
        realtime: bool = False,
    ) -> None:
        self.scenario = scenario
        self.geo = geo
        self.sysid = sysid
        self.scenario_digest = scenario_digest
        """SHA-256 of this vehicle's scenario (`scenarios.scenario_hash`), 32 bytes."""
        self.gcs_sysid = 255
        """Only this system may start a mission (SYSID_MYGCS)."""
        self.run: MissionRun | None = None
        self._refused: dict[int, StatusText] = {}
        self.hooks = hooks
        """Given to every accepted mission (`MissionRun.hooks`)."""
        self.realtime = realtime
        """Given to every accepted mission (`MissionRun.realtime`)."""

    @property
    def active(self) -> bool:
        """A mission is accepted, not finished nor given up: it, not the autopilot, moves the
        aircraft."""
        run = self.run
        return run is not None and not run.finished and run.abandoned is None

    def receive(self, message: PrivateMessage, source_sysid: int) -> list[Outgoing]:
        """Everything a private message from ``source_sysid`` makes this vehicle send."""
        if isinstance(message, MissionStart):
            if source_sysid != self.gcs_sysid:
                return []
            return self._on_start(message, source_sysid)
        run = self.run
        if run is None or source_sysid != run.source_sysid or run.abandoned is not None:
            return []
        if getattr(message, "mission_id", None) != run.start.mission_id:
            return []  # another mission's packet, perhaps a late one
        match message:
            case TargetPrior():
                return run.on_prior(message)
            case Tick():
                return run.on_tick(message)
            case SwarmPosition() | TargetDetection() | ThreatDetection():
                run.on_relay(message)
            case Rejoin():
                return run.on_rejoin(message)
        return []

    def _on_start(self, start: MissionStart, source_sysid: int) -> list[Outgoing]:
        run = self.run
        if run is not None and run.start.mission_id == start.mission_id:
            if run.abandoned is not None:
                text = f"{LEFT} {start.mission_id}: {run.abandoned}"
                return [StatusText(MAV_SEVERITY_WARNING, text)]
            return [self._accepted(start)]  # answer every repeat: an answer may be lost
        refusal = self._refused.get(start.mission_id)
        if refusal is not None:
            return [refusal]
        problem = self._problem(start)
        if problem is not None:
            text = f"{MISMATCH} (mission {start.mission_id}): {problem}"
            refusal = StatusText(MAV_SEVERITY_ERROR, text)
            _log.error("vehicle %d refuses mission %d: %s", self.sysid, start.mission_id, problem)
            self._refused[start.mission_id] = refusal
            return [refusal]
        self.run = MissionRun(
            scenario=self.scenario,
            geo=self.geo,
            start=start,
            sysid=self.sysid,
            source_sysid=source_sysid,
            hooks=self.hooks,
            realtime=self.realtime,
        )
        _log.info("vehicle %d accepts mission %d", self.sysid, start.mission_id)
        return [self._accepted(start)]

    @staticmethod
    def _accepted(start: MissionStart) -> StatusText:
        return StatusText(MAV_SEVERITY_INFO, f"HLAPF: mission {start.mission_id} accepted")

    def _problem(self, start: MissionStart) -> str | None:
        """Why this vehicle cannot fly ``start``, or None."""
        if start.scenario_hash != self.scenario_digest:
            return (
                f"vehicle {self.sysid} has scenario {self.scenario_digest.hex()[:12]}, "
                f"ground station {start.scenario_hash.hex()[:12]}"
            )
        if self.sysid not in start.sysids:
            last = start.sysids[-1]
            return f"system id {self.sysid} is not in {start.first_sysid}..{last}"
        if start.steps != self.scenario.steps or start.uav_count != self.scenario.uavs.count:
            return (
                f"steps/uavs {start.steps}/{start.uav_count} in the mission, "
                f"{self.scenario.steps}/{self.scenario.uavs.count} here"
            )
        return None

    def assign(self, cell: tuple[int, int]) -> None:
        """A CS assignment (DO_REPOSITION or a position target) during the mission."""
        if self.active and self.run is not None:
            self.run.assign(cell)

    def terminate(self) -> None:
        """DO_FLIGHTTERMINATION: not alive from the mission's next step."""
        if self.run is not None:
            self.run.terminate()

    def abandon(self, why: str) -> None:
        """Give the mission up (the ground station was away too long): no more steps, and
        its announcement is answered with `LEFT`, so that a returning ground station
        leaves this vehicle out."""
        run = self.run
        if self.active and run is not None:
            run.abandoned = why
            _log.warning("vehicle %d leaves mission %d: %s", self.sysid, run.start.mission_id, why)

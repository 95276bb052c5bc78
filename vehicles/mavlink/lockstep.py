"""The onboard planner of a networked mission, in lockstep with the ground station.

Charter (docs/lockstep.md is the contract; `vehicles.step` the one step):
`LockstepPlanner` turns the ground station's private messages into the
reports of the process's vehicles (one, or the several of
`vehicles.mavlink.squadron`, each a `Seat` of the run). HLAPF_MISSION_START
is checked against the process's own scenario (hash, system ids, steps) and
refused loudly with a STATUSTEXT; the priors are held until complete; each
HLAPF_TICK runs one step, with the same `vehicles.step.onboard_step` the
simulator calls for the whole swarm (here for the process's UAVs, in one
call), only when the process holds exactly the relays the tick counts; a
repeated tick gets the stored reports again; no step runs twice. Before
running step k the relays of step k-1 become the `Snapshot` the simulator
shares (`vehicles.step.share`).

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
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from protocol.geo import GridGeo
from protocol.messages import (
    SQUADRON_STATUS_VEHICLES,
    MissionStart,
    PlannerStatus,
    PrivateMessage,
    Rejoin,
    SquadronStatus,
    SwarmState,
    TargetDetection,
    TargetPrior,
    ThreatDetection,
    Tick,
)
from protocol.states import AssignmentState
from scenarios.grid import cell_centres_km, quantize_km, sensed_threat
from scenarios.model import Scenario
from scenarios.priors import TargetPrior as KnownPrior
from scenarios.priors import scenario_priors
from scenarios.schema import START_HEADING, start_cells
from scenarios.truth import TrackChunks
from vehicles.knowledge import NO_GOAL, Snapshot, SwarmKnowledge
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
Said = tuple[int, Outgoing]
"""A message one of the process's vehicles sends: (its system id, the message)."""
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

    states: dict[int, SwarmState] = field(default_factory=dict)
    """By first UAV."""
    targets: dict[int, TargetDetection] = field(default_factory=dict)
    """By target id."""
    threats: dict[int, ThreatDetection] = field(default_factory=dict)
    """By threat id."""

    def holds_exactly(self, tick: Tick) -> bool:
        return (len(self.states), len(self.targets), len(self.threats)) == (
            tick.state_count,
            tick.detection_count,
            tick.threat_count,
        )


SwarmArrays = tuple[
    npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.bool_], npt.NDArray[np.int64]
]


def swarm_arrays(states: dict[int, SwarmState], uav_count: int) -> SwarmArrays | None:
    """(cells, headings, alive, goal cells) of UAVs 0..uav_count-1 from one step's state relays
    (keyed by first UAV), or None unless they cover exactly those UAVs."""
    cells = np.zeros((uav_count, 2), dtype=np.int64)
    headings = np.zeros(uav_count, dtype=np.int64)
    alive = np.zeros(uav_count, dtype=bool)
    goals = np.full((uav_count, 2), NO_GOAL, dtype=np.int64)
    covered = 0
    for first in sorted(states):
        state = states[first]
        if first != covered or first + len(state.cells) > uav_count:
            return None
        span = slice(first, first + len(state.cells))
        cells[span] = state.cells
        headings[span] = state.headings
        alive[span] = state.alive
        goals[span] = [g if g is not None else (NO_GOAL, NO_GOAL) for g in state.goals]
        covered = span.stop
    return (cells, headings, alive, goals) if covered == uav_count else None


@dataclass(slots=True)
class Seat:
    """One UAV of a mission run: its place in the swarm and its state between steps."""

    sysid: int
    """Its system id (in its network)."""
    uav: int
    """Its index in the swarm (`MissionStart.layout`)."""
    cell: Cell
    """Where it is (the cell of its last step)."""
    heading: int
    """Its heading sector after its last step."""
    alive: bool = True
    terminate_pending: bool = False
    """Flight termination commanded: not alive from the next step."""
    state: AssignmentState = AssignmentState.NONE
    """The assignment state its last step reported."""
    field_magnitude: float = 0.0
    move_tier: int | None = None
    centre_km: FloatArray = field(default_factory=lambda: np.full(2, np.nan))
    """The assigned sub-area centre (eq. 14's goal); NaN without an assignment."""

    def assign(self, scenario: Scenario, cell: Cell) -> None:
        """A CS assignment: eq. (14) towards the centre of ``cell`` from the next step."""
        if self.alive:
            self.centre_km = cell_centres_km(scenario.area, cell)

    def terminate(self) -> None:
        """Flight termination: from the next step this UAV is reported not alive."""
        self.terminate_pending = True


class MissionRun:
    """One accepted mission on one vehicle process: its knowledge, truth, steps and reports.

    It flies the UAVs of `seats` (one for a simulated vehicle in a process of its
    own or a companion; several for the vehicles of `vehicles run --count K`,
    which share one knowledge and decide in one `onboard_step` call).
    """

    def __init__(
        self,
        *,
        scenario: Scenario,
        geo: GridGeo,
        start: MissionStart,
        uavs: Mapping[int, int],
        source_sysid: int,
        hooks: StepHooks | None = None,
        realtime: bool = False,
        squadron_status: bool = False,
    ) -> None:
        self.scenario = scenario
        self.geo = geo
        self.start = start
        self.source_sysid = source_sysid
        """The ground station that started it; only its messages count."""
        heading = START_HEADING[scenario.uavs.start_edge]
        cells = start_cells(scenario)
        self.seats: dict[int, Seat] = {}
        """This process's UAVs of the mission, by system id (ascending)."""
        for sysid in sorted(uavs):
            u = uavs[sysid]
            self.seats[sysid] = Seat(sysid=sysid, uav=u, cell=cells[u], heading=heading)
        if hooks is not None and len(self.seats) != 1:
            raise ValueError("step hooks (companion mode) fly one UAV per run")
        self.hooks = hooks
        """Companion mode's position fix and sensor (None: the simulated vehicle's own)."""
        self.realtime = realtime
        """The ground station ticks on the wall clock: a late report of ours leaves a stale
        relay of our position (ours wins), and missed steps are caught up (`_catch_up`)."""
        self.squadron_status = squadron_status
        """The seats' statuses go out as HLAPF_SQUADRON_STATUS (up to 12 in one message, each
        from the system id of its last vehicle), not one HLAPF_PLANNER_STATUS each."""
        self.sensor = MockSensor(scenario, TrackChunks(scenario, start.seed))
        """The mock sensor over the mission's truth (read only to sense), drawn a chunk of
        steps at a time as the steps come (a long mission's whole truth held a vehicle
        silent for seconds at its start)."""
        self._expected_priors = len(scenario.prior_targets)
        self._priors: dict[int, TargetPrior] = {}
        self.knowledge: SwarmKnowledge | None = None
        self.planner: OnboardPlanner | None = None
        if self._expected_priors == 0:
            self._hold_priors(())
        self.last_step = -1
        """The last step run (-1: none yet)."""
        self.abandoned: str | None = None
        """Why these vehicles gave the mission up (None: they fly it): no more steps."""
        self.rejoining: int | None = None
        """Re-admitted: the step we run with the others again; until then ticks only bring
        the relays of the steps we were out of (`on_rejoin`)."""
        self._rejoined: dict[int, tuple[int, int]] = {}
        """System id -> (out step, step) of the last HLAPF_REJOIN taken (a resend is a no-op)."""
        self.reports: dict[int, tuple[Said, ...]] = {}
        self._relays: dict[int, _Relays] = {}

    @property
    def only(self) -> Seat:
        """The seat of a run of one UAV (a companion's, a vehicle of a process of its own)."""
        if len(self.seats) != 1:
            raise ValueError(f"a run of {len(self.seats)} UAVs has no single seat")
        return next(iter(self.seats.values()))

    @property
    def finished(self) -> bool:
        """Every step of the mission has run."""
        return self.last_step >= self.start.steps

    @property
    def has_priors(self) -> bool:
        """All priors of the mission are held (step 0 may run)."""
        return self.knowledge is not None

    # --- input --------------------------------------------------------------------

    def on_prior(self, prior: TargetPrior) -> list[Said]:
        if self.knowledge is not None:
            return []
        self._priors[prior.index] = prior
        if len(self._priors) < prior.count or set(self._priors) != set(range(prior.count)):
            return []
        ordered = tuple(self._known_prior(self._priors[i]) for i in range(prior.count))
        out: list[Said] = []
        if ordered != scenario_priors(self.scenario):
            # The hash matched, so the wire or a conversion differs: say so, fly the wire's.
            first = next(iter(self.seats))
            _log.warning("vehicle %d: received priors differ from the scenario's", first)
            text = StatusText(MAV_SEVERITY_WARNING, "HLAPF: priors differ from scenario")
            out.extend((sysid, text) for sysid in self.seats)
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

    def on_relay(self, relay: SwarmState | TargetDetection | ThreatDetection) -> None:
        if relay.step < self.last_step:
            return  # a late copy of relays already used
        held = self._relays.setdefault(relay.step, _Relays())
        match relay:
            case SwarmState():
                held.states[relay.first_uav] = relay
            case TargetDetection():
                held.targets[relay.target_id] = relay
            case ThreatDetection():
                held.threats[relay.threat_id] = relay

    def on_tick(self, tick: Tick) -> list[Said]:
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
        if rejoining:
            self._back_in(k)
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

    def on_rejoin(self, rejoin: Rejoin) -> list[Said]:
        """The ground station re-admits our UAV `rejoin.vehicle_id` at step `rejoin.step`
        (docs/lockstep.md, Rejoin).

        It was out of steps `out_step`..`step - 1`: whatever this process ran of
        them (a step run before the link was lost, its report never recorded)
        is undone, and the UAV stands where the ground station recorded it,
        without an assignment (it released it). The relays of the steps missed
        follow, each with its tick: absorbed, not run (`on_tick`), so that the
        knowledge is the swarm's when step `step` runs with the others. The
        vehicles of one process were out together (one socket); one of them the
        ground station does not re-admit (it failed meanwhile) is not alive from
        then on, as the relays show it. A resent REJOIN changes nothing.
        """
        seat = self.seats.get(rejoin.vehicle_id)
        if seat is None or not seat.alive or seat.terminate_pending:
            return []
        key = (rejoin.out_step, rejoin.step)
        if self._rejoined.get(seat.sysid) == key or rejoin.step <= self.last_step:
            return []  # a resend, or a stale one
        if self.knowledge is None or self.knowledge.step < rejoin.out_step - 2:
            _log.warning(
                "vehicle %d: re-admitted from step %d, but it ran only %d steps of the mission",
                seat.sysid,
                rejoin.step,
                self.last_step + 1,
            )
            return []
        _log.warning(
            "vehicle %d: re-admitted at step %d (out from step %d)",
            seat.sysid,
            rejoin.step,
            rejoin.out_step,
        )
        self._rejoined[seat.sysid] = key
        self.rejoining = max(self.rejoining or 0, rejoin.step)
        self.last_step = min(self.last_step, rejoin.out_step - 1)
        for k in [k for k in self.reports if k > self.last_step]:
            del self.reports[k]
        seat.cell = (rejoin.cell_x, rejoin.cell_y)
        seat.heading = int(rejoin.heading_sector)
        seat.centre_km = np.full(2, np.nan)
        seat.state = AssignmentState.NONE
        return []

    def _back_in(self, k: int) -> None:
        """Step `k`, the first after a rejoin: a UAV of ours the swarm holds not alive and
        the ground station did not re-admit is out for good."""
        knowledge = self.knowledge
        assert knowledge is not None
        for seat in self.seats.values():
            back = self._rejoined.get(seat.sysid)
            if seat.alive and not knowledge.alive[seat.uav] and (back is None or back[1] != k):
                _log.warning("vehicle %d: not re-admitted at step %d, out", seat.sysid, k)
                seat.alive = False
                seat.centre_km = np.full(2, np.nan)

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
            "vehicle %s: steps %d..%d missed, rejoining",
            _ids(self.seats),
            self.last_step + 1,
            k - 1,
        )
        for step in range(knowledge.step + 1, k - 1):
            held = self._relays.pop(step, _Relays())
            filled = _Relays(dict(latest.states), held.targets, held.threats)
            if not self._share(step, filled):
                return False
        self.last_step = k - 1
        return True

    def assign(self, sysid: int, cell: Cell) -> None:
        """A CS assignment of UAV `sysid`: eq. (14) towards the centre of ``cell``."""
        seat = self.seats.get(sysid)
        if seat is not None:
            seat.assign(self.scenario, cell)

    def terminate(self, sysid: int) -> None:
        """Flight termination of UAV `sysid`: from the next step it is reported not alive."""
        seat = self.seats.get(sysid)
        if seat is not None:
            seat.terminate()

    # --- the step (gcs/sim.py) -------------------------------------------------------

    def _share(self, step: int, relays: _Relays) -> bool:
        """The relays of ``step`` into the knowledge: the simulator's `Snapshot` of it."""
        knowledge = self.knowledge
        assert knowledge is not None and self.planner is not None
        swarm = swarm_arrays(relays.states, self.start.uav_count)
        if swarm is None:
            _log.warning(
                "vehicle %s: step %d relays do not cover the swarm", _ids(self.seats), step
            )
            return False
        cells, headings, alive, goals = swarm
        for seat in self.seats.values():
            u = seat.uav
            if (int(cells[u, 0]), int(cells[u, 1])) == seat.cell:
                continue
            if self.realtime:  # our report was late: the relay is where we were before
                cells[u], headings[u] = seat.cell, seat.heading
            else:
                _log.warning("vehicle %d: step %d relay puts it elsewhere", seat.sysid, step)
        threats = relays.threats
        snapshot = Snapshot(
            step=step,
            cells=cells,
            headings=headings,
            alive=alive,
            goal_cells=goals,
            found=tuple(sorted(relays.targets)),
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

    def _run_step(self, k: int) -> tuple[Said, ...]:
        knowledge = self.knowledge
        assert knowledge is not None and self.planner is not None
        seats = list(self.seats.values())
        for seat in seats:
            seat.state = AssignmentState.NONE
            if k > 0 and seat.terminate_pending and seat.alive:
                seat.alive = False
                seat.centre_km = np.full(2, np.nan)
        fix = None
        if self.hooks is not None and self.only.alive:
            fix = self.hooks.position_fix(self, k)
        movers = [seat for seat in seats if seat.alive] if k > 0 else []
        if movers:
            # Lockstep: the goals of the relays, its own included, as the simulator decides
            # (the same cell as its DO_REPOSITION, which the ground station no longer waits
            # for before the tick). Real time: the assignment as it came.
            own = None if not self.realtime else np.array([s.centre_km for s in movers])
            decided = onboard_step(
                knowledge,
                self.planner,
                np.array([seat.uav for seat in movers], dtype=np.int64),
                own_goals_km=own,
            )
            for i, seat in enumerate(movers):
                seat.state = AssignmentState(int(decided.assignment_state[i]))
                if seat.state >= AssignmentState.RELEASED_ARRIVED:
                    seat.centre_km = np.full(2, np.nan)
                if fix is None:
                    seat.cell = (int(decided.cells[i, 0]), int(decided.cells[i, 1]))
                    seat.heading = int(decided.headings[i])
                    seat.field_magnitude = float(decided.field_magnitude[i])
                    seat.move_tier = int(decided.tier[i])
        if fix is not None:  # the aircraft is off the plan: report where it is, no move
            only = self.only
            only.cell, only.heading = fix
            only.field_magnitude, only.move_tier = 0.0, None
        seen: dict[int, tuple[list[Outgoing], list[Outgoing]]] = {}
        if self.hooks is not None:
            if self.only.alive:
                seen[self.only.sysid] = self.hooks.sense(self, k, knowledge)
        else:
            seen = self._sense(k, knowledge, [seat for seat in seats if seat.alive])
        out: list[Said] = []
        for seat in seats:
            targets, threats = seen.get(seat.sysid, ([], []))
            out.extend((seat.sysid, m) for m in (*targets, *threats))
            if not self.squadron_status:
                out.append((seat.sysid, self._status(k, seat, len(targets), len(threats))))
        if self.squadron_status:
            out.extend(self._squadron_statuses(k, seats, seen))
        return tuple(out)

    def _status(self, k: int, seat: Seat, detections: int, threats: int) -> PlannerStatus:
        """`seat`'s HLAPF_PLANNER_STATUS of step k."""
        return PlannerStatus(
            mission_id=self.start.mission_id,
            step=k,
            vehicle_id=seat.sysid,
            cell_x=seat.cell[0],
            cell_y=seat.cell[1],
            heading_sector=seat.heading,
            field_magnitude=seat.field_magnitude,
            assignment_state=seat.state,
            assignment_subarea=None,  # the ground station keeps the partition's books
            detection_count=detections,
            threat_count=threats,
            alive=seat.alive,
            move_tier=seat.move_tier,
        )

    def _squadron_statuses(
        self, k: int, seats: list[Seat], seen: Mapping[int, tuple[list[Outgoing], list[Outgoing]]]
    ) -> list[Said]:
        """The seats' statuses of step k as HLAPF_SQUADRON_STATUS messages (`_status` field for
        field), each from the system id of its last vehicle: after their detections."""
        out: list[Said] = []
        size = SQUADRON_STATUS_VEHICLES
        for chunk in (seats[i : i + size] for i in range(0, len(seats), size)):
            counts = [seen.get(seat.sysid, ((), ())) for seat in chunk]
            status = SquadronStatus(
                mission_id=self.start.mission_id,
                step=k,
                vehicle_ids=tuple(seat.sysid for seat in chunk),
                cells=tuple(seat.cell for seat in chunk),
                heading_sectors=tuple(seat.heading for seat in chunk),
                alive=tuple(seat.alive for seat in chunk),
                field_magnitudes=tuple(seat.field_magnitude for seat in chunk),
                assignment_states=tuple(seat.state for seat in chunk),
                assignment_subareas=(None,) * len(chunk),
                detection_counts=tuple(len(targets) for targets, _ in counts),
                threat_counts=tuple(len(threats) for _, threats in counts),
                move_tiers=tuple(seat.move_tier for seat in chunk),
            )
            out.append((chunk[-1].sysid, status))
        return out

    def sense_truth(
        self, k: int, knowledge: SwarmKnowledge, cell: Cell | None = None
    ) -> tuple[list[Outgoing], list[Outgoing]]:
        """The mock sensor at step k for the run's one UAV, in ``cell`` (default: its own):
        targets and threats the knowledge does not hold yet."""
        seat = self.only
        return self._sense(k, knowledge, [seat], cells=[seat.cell if cell is None else cell])[
            seat.sysid
        ]

    def _sense(
        self,
        k: int,
        knowledge: SwarmKnowledge,
        seats: list[Seat],
        cells: list[Cell] | None = None,
    ) -> dict[int, tuple[list[Outgoing], list[Outgoing]]]:
        """The mock sensor at step k for each of `seats` at its cell (or `cells`): the
        targets and threats each sees that the knowledge does not hold yet."""
        out: dict[int, tuple[list[Outgoing], list[Outgoing]]] = {
            seat.sysid: ([], []) for seat in seats
        }
        if not seats:
            return out
        sensor = self.sensor
        here = np.array([s.cell for s in seats] if cells is None else cells, dtype=np.int64)
        target_known = np.array([int(t) in knowledge.found_step for t in sensor.target_ids])
        threat_known = np.array([int(t) in knowledge.threats for t in sensor.threat_ids])
        rows = np.arange(len(seats), dtype=np.int64)
        sensed = sensor.sense(k, rows, here, target_known, threat_known)
        mission_id = self.start.mission_id
        for row, t in sensed.targets:
            seat = seats[int(row)]
            lat, lon = self.geo.km_to_latlon(*sensor.tracks_km[k, t])
            out[seat.sysid][0].append(
                TargetDetection(
                    mission_id=mission_id,
                    step=k,
                    vehicle_id=seat.sysid,
                    target_id=int(sensor.target_ids[t]),
                    lat_deg=lat,
                    lon_deg=lon,
                )
            )
        for row, m in sensed.threats:
            seat = seats[int(row)]
            threat = self.scenario.threats[m]
            lat, lon = self.geo.km_to_latlon(*threat.centre_km)
            out[seat.sysid][1].append(
                ThreatDetection(
                    mission_id=mission_id,
                    step=k,
                    vehicle_id=seat.sysid,
                    threat_id=threat.id,
                    lat_deg=lat,
                    lon_deg=lon,
                    radius_m=threat.radius_km * 1000.0,
                )
            )
        return out


def _ids(seats: Mapping[int, Seat]) -> str:
    ids = list(seats)
    return str(ids[0]) if len(ids) == 1 else f"{ids[0]}..{ids[-1]}"


class LockstepPlanner:
    """The lockstep side of one vehicle process: which mission its vehicles fly, and their
    refusals.

    One planner serves every vehicle of a process (`sysids`): a message of the
    ground station is handled once for all of them, and what it makes them
    send comes back as (system id, message) pairs (`Said`), each to be sent
    from that vehicle's system id.
    """

    def __init__(
        self,
        *,
        scenario: Scenario,
        geo: GridGeo,
        sysids: Sequence[int],
        scenario_digest: bytes,
        uav_of: Mapping[int, int] | None = None,
        hooks: StepHooks | None = None,
        realtime: bool = False,
        squadron_status: bool = False,
    ) -> None:
        self.scenario = scenario
        self.geo = geo
        self.sysids = tuple(sorted(sysids))
        """The system ids of this process's vehicles."""
        if not self.sysids:
            raise ValueError("a lockstep planner needs at least one vehicle")
        self.uav_of = dict(uav_of) if uav_of is not None else None
        """Each vehicle's swarm index as configured (its start cell); a mission that
        places it elsewhere is refused. None: network 0's (a companion)."""
        self.scenario_digest = scenario_digest
        """SHA-256 of this process's scenario (`scenarios.scenario_hash`), 32 bytes."""
        self.gcs_sysid = 255
        """Only this system may start a mission (SYSID_MYGCS)."""
        self.run: MissionRun | None = None
        self._refused: dict[int, list[Said]] = {}
        self.hooks = hooks
        """Given to every accepted mission (`MissionRun.hooks`)."""
        self.realtime = realtime
        """Given to every accepted mission (`MissionRun.realtime`)."""
        self.squadron_status = squadron_status
        """Given to every accepted mission (`MissionRun.squadron_status`)."""

    @property
    def active(self) -> bool:
        """A mission is accepted, not finished nor given up: it, not the autopilot, moves the
        aircraft."""
        run = self.run
        return run is not None and not run.finished and run.abandoned is None

    def active_for(self, sysid: int) -> bool:
        """Vehicle `sysid` flies an accepted mission that is not finished."""
        return self.active and self.run is not None and sysid in self.run.seats

    def seat(self, sysid: int) -> Seat | None:
        """Vehicle `sysid`'s seat in the current mission, if it has one."""
        return None if self.run is None else self.run.seats.get(sysid)

    def receive(self, message: PrivateMessage, source_sysid: int) -> list[Said]:
        """Everything a private message from ``source_sysid`` makes these vehicles send."""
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
            case SwarmState() | TargetDetection() | ThreatDetection():
                run.on_relay(message)
            case Rejoin():
                return run.on_rejoin(message)
        return []

    def _on_start(self, start: MissionStart, source_sysid: int) -> list[Said]:
        run = self.run
        if run is not None and run.start.mission_id == start.mission_id:
            if run.abandoned is not None:
                left = f"{LEFT} {start.mission_id}: {run.abandoned}"
                return [(sysid, StatusText(MAV_SEVERITY_WARNING, left)) for sysid in run.seats]
            # answer every repeat: an answer may be lost
            return self._accepted(start, run.seats) + self._refused.get(start.mission_id, [])
        refusals = self._refused.get(start.mission_id)
        if refusals is not None:
            return list(refusals)
        problems = {sysid: self._problem(start, sysid) for sysid in self.sysids}
        flying = [sysid for sysid, problem in problems.items() if problem is None]
        refusals = []
        for sysid, problem in problems.items():
            if problem is None:
                continue
            text = f"{MISMATCH} (mission {start.mission_id}): {problem}"
            _log.error("vehicle %d refuses mission %d: %s", sysid, start.mission_id, problem)
            refusals.append((sysid, StatusText(MAV_SEVERITY_ERROR, text)))
        self._refused[start.mission_id] = refusals
        if not flying:
            return list(refusals)
        self.run = MissionRun(
            scenario=self.scenario,
            geo=self.geo,
            start=start,
            uavs={sysid: self._uav(start, sysid) for sysid in flying},
            source_sysid=source_sysid,
            hooks=self.hooks,
            realtime=self.realtime,
            squadron_status=self.squadron_status,
        )
        _log.info("vehicle %s accepts mission %d", _ids(self.run.seats), start.mission_id)
        return self._accepted(start, self.run.seats) + refusals

    @staticmethod
    def _accepted(start: MissionStart, sysids: Iterable[int]) -> list[Said]:
        text = StatusText(MAV_SEVERITY_INFO, f"HLAPF: mission {start.mission_id} accepted")
        return [(sysid, text) for sysid in sysids]

    def _problem(self, start: MissionStart, sysid: int) -> str | None:
        """Why vehicle `sysid` cannot fly ``start``, or None."""
        if start.scenario_hash != self.scenario_digest:
            return (
                f"vehicle {sysid} has scenario {self.scenario_digest.hex()[:12]}, "
                f"ground station {start.scenario_hash.hex()[:12]}"
            )
        if start.steps != self.scenario.steps or start.uav_count != self.scenario.uavs.count:
            return (
                f"steps/uavs {start.steps}/{start.uav_count} in the mission, "
                f"{self.scenario.steps}/{self.scenario.uavs.count} here"
            )
        layout = start.layout
        here = None if self.uav_of is None else self.uav_of.get(sysid)
        if here is None:
            if sysid not in start.sysids:
                return f"system id {sysid} is not in {start.first_sysid}..{start.sysids[-1]}"
            return None
        if layout.sysid_of(here) != sysid:
            where = f"system id {layout.sysid_of(here)}"
            if layout.networks > 1:
                where += f" of network {layout.network_of(here)}"
            return f"system id {sysid} is UAV {here} here; the mission has UAV {here} at {where}"
        return None

    def _uav(self, start: MissionStart, sysid: int) -> int:
        """Vehicle `sysid`'s swarm index: as configured, else network 0's."""
        if self.uav_of is not None and sysid in self.uav_of:
            return self.uav_of[sysid]
        uav = start.layout.uav_of(0, sysid)
        assert uav is not None  # `_problem` refused the others
        return uav

    def assign(self, sysid: int, cell: Cell) -> None:
        """A CS assignment of vehicle `sysid` (DO_REPOSITION or a position target)."""
        if self.active and self.run is not None:
            self.run.assign(sysid, cell)

    def terminate(self, sysid: int) -> None:
        """DO_FLIGHTTERMINATION of vehicle `sysid`: not alive from the mission's next step."""
        if self.run is not None:
            self.run.terminate(sysid)

    def abandon(self, why: str) -> None:
        """Give the mission up (the ground station was away too long): no more steps, and
        its announcement is answered with `LEFT`, so that a returning ground station
        leaves these vehicles out."""
        run = self.run
        if self.active and run is not None:
            run.abandoned = why
            _log.warning(
                "vehicle %s leaves mission %d: %s", _ids(run.seats), run.start.mission_id, why
            )

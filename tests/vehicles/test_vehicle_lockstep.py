"""A vehicle in lockstep moves exactly as the in-process simulator moves its UAV.

Each vehicle object is driven through a whole short mission (no network, but
every message is packed and parsed by the real codec) by a stand-in ground
station that feeds it the simulator's own record: the relays of every step
(states, first detections, new threats), the cloud server's assignments as
DO_REPOSITION and the failures as DO_FLIGHTTERMINATION. Every move, detection
and threat the vehicle reports is compared with `gcs.sim.simulate`, for
vehicles each on its own and for vehicles sharing a process
(`vehicles.mavlink.squadron`: one knowledge, one step for all of them).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pytest

from gcs.result import RunResult
from gcs.sim import simulate
from protocol import ardupilot, codec, encoding
from protocol.geo import scenario_geo
from protocol.heading import step_to_sector
from protocol.messages import (
    MissionStart,
    Planner,
    PlannerStatus,
    PrivateMessage,
    Rejoin,
    SquadronStatus,
    SwarmState,
    TargetDetection,
    TargetPrior,
    ThreatDetection,
    Tick,
    swarm_states,
)
from scenarios import Scenario, load_scenario, scenario_hash
from scenarios.failures import failure_schedule
from scenarios.priors import scenario_priors
from scenarios.schema import START_HEADING
from vehicles.mavlink.squadron import Squadron
from vehicles.mavlink.vehicle import Vehicle, VehicleConfig

GCS = (255, 190)
MISSION_ID = 77


def short_mission(**extra: Any) -> Scenario:
    """The paper's mission, small: 4 UAVs, 40 steps, the CS active from the start, a failure."""
    return load_scenario(
        "paper",
        uavs=4,
        steps=40,
        overrides=["cs.activation_remaining_targets=12"],
        failures=[(1, 25)],
        **extra,
    )


def wire(msg: Any, sender: tuple[int, int]) -> Any:
    """``msg`` as the receiver sees it: packed by the sender's codec, parsed by a fresh one."""
    data = codec.pack(codec.make_mavlink(*sender), msg)
    (parsed,) = codec.make_mavlink(0, 0).parse_buffer(data)
    return parsed


class Alone:
    """A vehicle in a process of its own, as a squadron of one answers."""

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.sysids = [vehicle.sysid]

    def receive(self, msg: Any, now_s: float) -> list[tuple[int, Any]]:
        return [(self.vehicle.sysid, r) for r in self.vehicle.receive(msg, now_s)]


def processes(scenario: Scenario, per_process: int) -> list[Alone | Squadron]:
    """The swarm's vehicles, alone (1) or `per_process` to a squadron."""
    configs = [VehicleConfig(sysid=u + 1, scenario=scenario) for u in range(scenario.uavs.count)]
    if per_process == 1:
        return [Alone(Vehicle(c, now_s=0.0)) for c in configs]
    groups = [configs[i : i + per_process] for i in range(0, len(configs), per_process)]
    return [Squadron(g, now_s=0.0) for g in groups]


@dataclass
class Station:
    """A stand-in ground station: talks to the vehicles over the codec, no sockets."""

    scenario: Scenario
    processes: list[Alone | Squadron]
    now_s: float = 0.0
    inbox: dict[int, list[Any]] = field(default_factory=dict)

    def _deliver(self, process: Alone | Squadron, msg: Any) -> dict[int, list[Any]]:
        self.now_s += 0.001
        out: dict[int, list[Any]] = {sysid: [] for sysid in process.sysids}
        for sysid, reply in process.receive(wire(msg, GCS), self.now_s):
            out[sysid].append(wire(reply, (sysid, 1)))
        return out

    def send(self, sysid: int, msg: Any) -> list[Any]:
        """Deliver one message to vehicle ``sysid``'s process; its answers, parsed."""
        (process,) = [p for p in self.processes if sysid in p.sysids]
        return self._deliver(process, msg)[sysid]

    def broadcast(self, typed: PrivateMessage) -> dict[int, list[Any]]:
        """One copy to each process (as `Station.send_bundle` does); answers by system id."""
        msg = encoding.to_mavlink(typed)
        out: dict[int, list[Any]] = {}
        for process in self.processes:
            out.update(self._deliver(process, msg))
        return out

    def command(self, sysid: int, request: Any) -> int:
        replies = self.send(sysid, request.to_message())
        acks = [r for r in replies if r.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1 and acks[0].command == request.command
        return int(acks[0].result)


def private(replies: list[Any]) -> list[PrivateMessage]:
    return [t for r in replies if (t := encoding.from_mavlink(r)) is not None]


def vehicle_reports(
    reports: dict[int, list[PrivateMessage]],
) -> dict[int, tuple[list[PrivateMessage], PlannerStatus]]:
    """Each vehicle's sightings and status of a step, from what each vehicle sent: its own
    HLAPF_PLANNER_STATUS (a vehicle alone), or its entry of the HLAPF_SQUADRON_STATUS its
    squadron's last vehicle sends (a squadron), which comes after every sighting."""
    statuses: dict[int, PlannerStatus] = {}
    sightings: dict[int, list[PrivateMessage]] = {}
    for sender, messages in reports.items():
        sightings[sender] = []
        for m in messages:
            if isinstance(m, PlannerStatus):
                assert m.vehicle_id == sender and m is messages[-1]
                statuses[sender] = m
            elif isinstance(m, SquadronStatus):
                assert m.vehicle_ids[-1] == sender and m is messages[-1]
                statuses.update((s.vehicle_id, s) for s in m.statuses())
            else:
                sightings[sender].append(m)
    assert sorted(statuses) == sorted(reports)
    return {sysid: (sightings[sysid], statuses[sysid]) for sysid in reports}


def start_mission(station: Station, planner: Planner, seed: int) -> None:
    scenario = station.scenario
    geo = scenario_geo(scenario)
    start = MissionStart(
        mission_id=MISSION_ID,
        seed=seed,
        steps=scenario.steps,
        planner=planner,
        scenario_hash=bytes.fromhex(scenario_hash(scenario)),
        uav_count=scenario.uavs.count,
        first_sysid=1,
    )
    for sysid, replies in station.broadcast(start).items():
        texts = [r.text for r in replies if r.get_type() == "STATUSTEXT"]
        assert texts == [f"HLAPF: mission {MISSION_ID} accepted"], (sysid, texts)
    priors = scenario_priors(scenario)
    for i, p in enumerate(priors):
        lat, lon = geo.km_to_latlon(*p.position_km)
        prior = TargetPrior(
            mission_id=MISSION_ID,
            target_id=p.target_id,
            index=i,
            count=len(priors),
            lat_deg=lat,
            lon_deg=lon,
            speed_m_s=p.speed_m_s,
            heading_rad=p.heading_rad,
            value=p.value,
        )
        for replies in station.broadcast(prior).values():
            assert replies == []  # the priors are the simulator's to the bit: no warning


def headings_of(scenario: Scenario, result: RunResult) -> np.ndarray:
    """(steps + 1, n) headings: a move's direction, or the previous heading when it stayed."""
    cells = result.uav_cells
    out = np.empty(cells.shape[:2], dtype=np.int64)
    out[0] = START_HEADING[scenario.uavs.start_edge]
    for k in range(1, cells.shape[0]):
        for u in range(cells.shape[1]):
            dx, dy = (int(v) for v in cells[k, u] - cells[k - 1, u])
            out[k, u] = out[k - 1, u] if (dx, dy) == (0, 0) else step_to_sector(dx, dy)
    return out


def sim_relays(scenario: Scenario, result: RunResult, k: int) -> list[PrivateMessage]:
    """The relays of step k as a ground station would send them, from the simulator's record."""
    geo = scenario_geo(scenario)
    headings = headings_of(scenario, result)
    goals = result.goal_cells()[k]
    n = scenario.uavs.count
    relays: list[PrivateMessage] = list(
        swarm_states(
            mission_id=MISSION_ID,
            step=k,
            cells=[
                (int(result.uav_cells[k, u, 0]), int(result.uav_cells[k, u, 1])) for u in range(n)
            ],
            headings=[int(headings[k, u]) for u in range(n)],
            alive=[bool(result.uav_alive[k, u]) for u in range(n)],
            goals=[
                None if goals[u, 0] < 0 else (int(goals[u, 0]), int(goals[u, 1])) for u in range(n)
            ],
        )
    )
    found: dict[int, TargetDetection] = {}  # one per target, the first in UAV order
    for d in sorted((d for d in result.detections if d.step == k), key=lambda d: d.uav):
        lat, lon = geo.km_to_latlon(*d.position_km)
        found.setdefault(
            d.target_id,
            TargetDetection(
                mission_id=MISSION_ID,
                step=k,
                vehicle_id=d.uav + 1,
                target_id=d.target_id,
                lat_deg=lat,
                lon_deg=lon,
            ),
        )
    relays.extend(found[t] for t in sorted(found))
    for t in scenario.threats:
        if result.threat_known_step.get(t.id) == k:
            lat, lon = geo.km_to_latlon(*t.centre_km)
            relays.append(
                ThreatDetection(
                    mission_id=MISSION_ID,
                    step=k,
                    vehicle_id=1,
                    threat_id=t.id,
                    lat_deg=lat,
                    lon_deg=lon,
                    radius_m=t.radius_km * 1000.0,
                )
            )
    return relays


def assign(station: Station, result: RunResult, k: int) -> None:
    """The cloud server's assignments of step k, as DO_REPOSITION, each acknowledged."""
    scenario = station.scenario
    geo = scenario_geo(scenario)
    for a in result.assignments:
        if a.step == k:
            lat_e7, lon_e7 = geo.cell_to_e7(*a.centre_cell)
            reposition = ardupilot.do_reposition(
                a.uav_id + 1, lat_e7=lat_e7, lon_e7=lon_e7, alt_m=scenario.uavs.altitude_m
            )
            assert station.command(a.uav_id + 1, reposition) == 0


def tick_after(k: int, relays: list[PrivateMessage]) -> Tick:
    return Tick(
        step=k + 1,
        mission_id=MISSION_ID,
        state_count=sum(isinstance(r, SwarmState) for r in relays),
        detection_count=sum(isinstance(r, TargetDetection) for r in relays),
        threat_count=sum(isinstance(r, ThreatDetection) for r in relays),
    )


@pytest.mark.parametrize(
    ("planner", "per_process"),
    [
        (Planner.HL_APF, 1),
        (Planner.IAPF, 1),
        (Planner.HAPF_ACO, 1),
        (Planner.HL_APF, 4),
        (Planner.HL_APF, 3),
        (Planner.HAPF_ACO, 2),
    ],
)
def test_every_move_equals_the_simulator(planner: Planner, per_process: int) -> None:
    scenario = short_mission()
    seed = 3
    result = simulate(scenario, planner, seed)
    n = scenario.uavs.count
    station = Station(scenario, processes(scenario, per_process))
    start_mission(station, planner, seed)
    failures = {(u, k) for u, k in result.failures}
    tick = Tick(step=0, mission_id=MISSION_ID, state_count=0, detection_count=0, threat_count=0)
    for k in range(scenario.steps + 1):
        for u in range(n):
            if (u, k) in failures:
                m = codec.mavlink_module()
                terminate = ardupilot.CommandLong(
                    target_system=u + 1,
                    target_component=1,
                    command=m.MAV_CMD_DO_FLIGHTTERMINATION,
                    param1=1.0,
                )
                assert station.command(u + 1, terminate) == m.MAV_RESULT_ACCEPTED
        sent = {sysid: private(r) for sysid, r in station.broadcast(tick).items()}
        kinds = {type(m) for messages in sent.values() for m in messages}
        sizes = {len(p.sysids) for p in station.processes}  # a process of one: its own status
        assert (SquadronStatus in kinds, PlannerStatus in kinds) == (max(sizes) > 1, 1 in sizes)
        reports = vehicle_reports(sent)
        found_now = {t for t, s in result.found_step.items() if s == k}
        threats_now = {t for t, s in result.threat_known_step.items() if s == k}
        reported_threats: set[int] = set()
        for u in range(n):
            sightings, status = reports[u + 1]
            assert (status.step, status.mission_id) == (k, MISSION_ID)
            assert (status.cell_x, status.cell_y) == tuple(result.uav_cells[k, u]), (k, u)
            assert status.alive == bool(result.uav_alive[k, u]), (k, u)
            seen = {s.target_id for s in sightings if isinstance(s, TargetDetection)}
            first = {d.target_id for d in result.detections if d.step == k and d.uav == u}
            assert first <= seen <= found_now, (k, u)
            threats = {s.threat_id for s in sightings if isinstance(s, ThreatDetection)}
            assert threats <= threats_now, (k, u)
            reported_threats |= threats
            assert (status.detection_count, status.threat_count) == (len(seen), len(threats))
        assert reported_threats == threats_now, k
        if k == scenario.steps:
            break
        relays = sim_relays(scenario, result, k)
        for relay in relays:
            station.broadcast(relay)
        assign(station, result, k)
        tick = tick_after(k, relays)
    if planner is Planner.HL_APF:
        assert result.assignments and result.releases and result.failures  # all exercised


def test_a_process_of_one_vehicle_reports_its_own_planner_status() -> None:
    """A squadron status is for vehicles that share an endpoint: one vehicle alone in its
    process sends HLAPF_PLANNER_STATUS (41 bytes on the wire, not a squadron's arrays)."""
    scenario = short_mission()
    station = Station(scenario, [Squadron([VehicleConfig(sysid=1, scenario=scenario)], now_s=0.0)])
    start_mission(station, Planner.IAPF, 3)
    tick = Tick(step=0, mission_id=MISSION_ID, state_count=0, detection_count=0, threat_count=0)
    sent = private(station.broadcast(tick)[1])
    assert [type(m) for m in sent][-1:] == [PlannerStatus]
    assert not any(isinstance(m, SquadronStatus) for m in sent)


def test_a_squadron_of_thirteen_reports_in_two_squadron_statuses_equal_to_thirteen_alone() -> None:
    """Twelve vehicles to an HLAPF_SQUADRON_STATUS (MAVLink's 255-byte payload): a squadron
    of 13 sends two each step, from system ids 12 and 13, whose entries are, field for
    field, the HLAPF_PLANNER_STATUS each vehicle sends in a process of its own."""
    scenario = load_scenario("paper", uavs=13, steps=6)
    squadron = Station(scenario, processes(scenario, 13))
    alone = Station(scenario, processes(scenario, 1))
    tick = Tick(step=0, mission_id=MISSION_ID, state_count=0, detection_count=0, threat_count=0)
    for station in (squadron, alone):
        start_mission(station, Planner.HL_APF, 5)
    for k in range(scenario.steps + 1):
        grouped = {sysid: private(r) for sysid, r in squadron.broadcast(tick).items()}
        single = {sysid: private(r) for sysid, r in alone.broadcast(tick).items()}
        senders = {
            sysid: m.vehicle_ids
            for sysid, messages in grouped.items()
            for m in messages
            if isinstance(m, SquadronStatus)
        }
        assert senders == {12: tuple(range(1, 13)), 13: (13,)}, k
        assert vehicle_reports(grouped) == vehicle_reports(single), k
        if k == scenario.steps:
            break
        statuses = [status for _, status in vehicle_reports(single).values()]
        relays = swarm_states(
            mission_id=MISSION_ID,
            step=k,
            cells=[(s.cell_x, s.cell_y) for s in statuses],
            headings=[int(s.heading_sector) for s in statuses],
            alive=[s.alive for s in statuses],
            goals=[None] * 13,
        )
        for station in (squadron, alone):
            for relay in relays:
                station.broadcast(relay)
        tick = Tick(
            step=k + 1, mission_id=MISSION_ID, state_count=1, detection_count=0, threat_count=0
        )


def test_a_squadron_rejoins_and_its_seat_failed_while_out_stays_down() -> None:
    """UAVs 2 and 3 share a process that falls silent after step 9 (their outage, 10 to 20);
    UAV 3 fails meanwhile (the seed's draw at 15). The ground station's HLAPF_REJOIN bundle
    (the relays of steps 9..19, each with its tick) re-admits UAV 2 alone: every report
    of step 20 on is the simulator's, UAV 3's not alive at the cell it was left in."""
    out, back, fail_at = 10, 20, 15
    scenario = load_scenario(
        "paper",
        uavs=4,
        steps=40,
        failures=[(1, fail_at)],
        outages=[(2, out, back), (3, out, back)],
    )
    seed = next(s for s in range(200) if failure_schedule(scenario, s)[fail_at] == [3])
    result = simulate(scenario, Planner.HL_APF, seed)
    assert result.rejoins == [(2, back)] and not result.uav_alive[back:, 3].any()
    headings = headings_of(scenario, result)
    station = Station(scenario, processes(scenario, 2))
    here, away = station.processes
    start_mission(station, Planner.HL_APF, seed)

    def relays_of(k: int) -> list[PrivateMessage]:
        relays = sim_relays(scenario, result, k)
        if k != back - 1:
            return relays
        # what the ground station relays before step `back`: UAV 2 alive again
        return [
            replace(r, alive=tuple(a or u == 2 for u, a in zip(r.uavs, r.alive, strict=True)))
            if isinstance(r, SwarmState)
            else r
            for r in relays
        ]

    tick = Tick(step=0, mission_id=MISSION_ID, state_count=0, detection_count=0, threat_count=0)
    for k in range(scenario.steps + 1):
        live = [here] if out <= k < back else [here, away]
        reports: dict[int, list[Any]] = {}
        for process in live:
            reports.update(station._deliver(process, encoding.to_mavlink(tick)))
        assert len(reports) == 2 * len(live)
        for sysid, (_, status) in vehicle_reports(
            {s: private(replies) for s, replies in reports.items()}
        ).items():
            assert status.step == k
            assert (status.cell_x, status.cell_y) == tuple(result.uav_cells[k, sysid - 1]), k
            assert status.alive == bool(result.uav_alive[k, sysid - 1]), (k, sysid)
        if k == scenario.steps:
            break
        relays = relays_of(k)
        for process in [here] if out - 1 <= k < back else [here, away]:
            for relay in relays:
                station._deliver(process, encoding.to_mavlink(relay))
        if k == back - 1:
            bundle: list[PrivateMessage] = [
                Rejoin(
                    mission_id=MISSION_ID,
                    step=back,
                    vehicle_id=3,
                    out_step=out,
                    cell_x=int(result.uav_cells[out - 1, 2, 0]),
                    cell_y=int(result.uav_cells[out - 1, 2, 1]),
                    heading_sector=int(headings[out - 1, 2]),
                )
            ]
            for s in range(out - 1, back):
                bundle += [*relays_of(s), tick_after(s, relays_of(s))]
            for m in [*bundle, bundle[0]]:  # a resent REJOIN changes nothing
                station._deliver(away, encoding.to_mavlink(m))
        assign(station, result, k)
        tick = tick_after(k, relays)


def test_a_squadron_follows_up_its_vehicles_only_when_a_relay_moves_the_mission(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A step's relays (one HLAPF_SWARM_STATE per 24 UAVs, the detections) change no aircraft
    of a squadron until the tick: its vehicles are not followed up for each of them, so the
    relays of a swarm of N cost a process of K vehicles O(N), not O(N x K)."""
    scenario = short_mission()
    seed = 3
    result = simulate(scenario, Planner.HL_APF, seed)
    station = Station(scenario, processes(scenario, scenario.uavs.count))
    (squadron,) = station.processes
    assert isinstance(squadron, Squadron)
    start_mission(station, Planner.HL_APF, seed)
    followed: list[int] = []
    real = Vehicle.after_lockstep

    def counted(self: Vehicle, *args: Any) -> list[Any]:
        followed.append(self.sysid)
        return real(self, *args)

    monkeypatch.setattr(Vehicle, "after_lockstep", counted)
    tick = Tick(step=0, mission_id=MISSION_ID, state_count=0, detection_count=0, threat_count=0)
    station.broadcast(tick)
    assert followed == squadron.sysids  # the tick ran step 0: every vehicle reports
    relays = sim_relays(scenario, result, 0)
    assert relays
    followed.clear()
    for relay in relays:
        assert station.broadcast(relay) == {s: [] for s in squadron.sysids}
    assert followed == []
    station.broadcast(tick_after(0, relays))
    assert followed == squadron.sysids


def test_a_squadron_polls_its_due_vehicles_only_and_sends_what_each_alone_would(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Between two deadlines a poll of the squadron polls no vehicle; over a run of polls
    and messages each vehicle sends what it sends in a process of its own."""
    scenario = short_mission()
    configs = [VehicleConfig(sysid=u + 1, scenario=scenario) for u in range(3)]
    squadron = Squadron(configs, now_s=0.0, unix_clock=lambda: 1e9)
    alone = [Vehicle(c, now_s=0.0, unix_clock=lambda: 1e9) for c in configs]
    heartbeat = wire(codec.mavlink_module().MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), GCS)
    polls: list[int] = []
    real = Vehicle.poll

    def counted(self: Vehicle, now_s: float) -> list[Any]:
        if self in squadron.vehicles.values():
            polls.append(self.sysid)
        return real(self, now_s)

    monkeypatch.setattr(Vehicle, "poll", counted)
    idle = 0
    for i in range(200):
        now_s = 0.037 * i
        if i % 27 == 0:  # the ground station's heartbeat, to every vehicle
            got = squadron.receive(heartbeat, now_s)
            want = [(v.sysid, m) for v in alone for m in v.receive(heartbeat, now_s)]
            assert _shown(got) == _shown(want)
        before = squadron.deadline_s
        polls.clear()
        got = squadron.poll(now_s)
        want = [(v.sysid, m) for v in alone for m in v.poll(now_s)]
        assert _shown(got) == _shown(want), now_s
        if before is not None and before > now_s:
            assert polls == [] and got == []
            idle += 1
        else:
            assert polls and set(polls) == {s for s, _ in got}
    assert idle > 50  # most wakes find no vehicle due


def _shown(sent: list[tuple[int, Any]]) -> list[tuple[int, str, dict[str, Any]]]:
    return sorted(((s, m.get_type(), m.to_dict()) for s, m in sent), key=lambda x: (x[0], x[1]))

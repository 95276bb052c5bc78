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

from dataclasses import dataclass, field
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
    SwarmState,
    TargetDetection,
    TargetPrior,
    ThreatDetection,
    Tick,
    swarm_states,
)
from scenarios import Scenario, load_scenario, scenario_hash
from scenarios.priors import scenario_priors
from scenarios.schema import START_HEADING
from vehicles.mavlink.squadron import Squadron
from vehicles.mavlink.vehicle import Vehicle, VehicleConfig

GCS = (255, 190)
MISSION_ID = 77
PLANNERS = {"iapf": Planner.IAPF, "hl-apf": Planner.HL_APF, "hapf-aco": Planner.HAPF_ACO}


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
    [("hl-apf", 1), ("iapf", 1), ("hapf-aco", 1), ("hl-apf", 4), ("hl-apf", 3), ("hapf-aco", 2)],
)
def test_every_move_equals_the_simulator(planner: str, per_process: int) -> None:
    scenario = short_mission()
    seed = 3
    result = simulate(scenario, planner, seed)
    n = scenario.uavs.count
    geo = scenario_geo(scenario)
    station = Station(scenario, processes(scenario, per_process))
    start_mission(station, PLANNERS[planner], seed)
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
        reports = {sysid: private(r) for sysid, r in station.broadcast(tick).items()}
        found_now = {t for t, s in result.found_step.items() if s == k}
        threats_now = {t for t, s in result.threat_known_step.items() if s == k}
        reported_threats: set[int] = set()
        for u in range(n):
            *sightings, status = reports[u + 1]
            assert isinstance(status, PlannerStatus)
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
        for a in result.assignments:
            if a.step == k:
                lat_e7, lon_e7 = geo.cell_to_e7(*a.centre_cell)
                reposition = ardupilot.do_reposition(
                    a.uav_id + 1, lat_e7=lat_e7, lon_e7=lon_e7, alt_m=scenario.uavs.altitude_m
                )
                assert station.command(a.uav_id + 1, reposition) == 0
        tick = tick_after(k, relays)
    if planner == "hl-apf":
        assert result.assignments and result.releases and result.failures  # all exercised

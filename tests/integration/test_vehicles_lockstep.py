"""A lockstep mission over real UDP with spawned vehicles equals `gcs simulate`.

The ground-station side here is a minimal driver of docs/lockstep.md on
`protocol.link`, built on the simulator's own `gcs.mission.MissionLog` (the
cloud server and metrics); the vehicles are `vehicles spawn` children. The run's
summary must equal `gcs.sim.simulate(...).summary()` key for key.
"""

from __future__ import annotations

import asyncio
import signal
import socket
import subprocess
import sys
from dataclasses import dataclass, field

import pytest

from gcs.mission import MissionLog, Sighting, StepReport, StepReports, ThreatSighting
from gcs.sim import simulate
from protocol import ardupilot, codec, encoding
from protocol.command import CommandInt, CommandLong
from protocol.geo import scenario_geo
from protocol.link import MavlinkLink, open_link
from protocol.messages import (
    MissionStart,
    Planner,
    PlannerStatus,
    PrivateMessage,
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
from scenarios.model import ThreatSpec
from scenarios.priors import scenario_priors
from scenarios.truth import draw_motion, target_tracks

pytestmark = [pytest.mark.integration, pytest.mark.timeout(90)]

MISSION = 4242
SEED = 5
SCENARIO_ARGS = [
    "--uavs",
    "3",
    "--steps",
    "30",
    "--set",
    "cs.activation_remaining_targets=12",
    "--fail",
    "1@20",
]


def scenario_of_args() -> Scenario:
    return load_scenario(
        "paper",
        uavs=3,
        steps=30,
        overrides=["cs.activation_remaining_targets=12"],
        failures=[(1, 20)],
    )


@dataclass
class Collected:
    """What one vehicle sent for one step."""

    targets: dict[int, TargetDetection] = field(default_factory=dict)
    threats: dict[int, ThreatDetection] = field(default_factory=dict)
    status: PlannerStatus | None = None

    @property
    def complete(self) -> bool:
        s = self.status
        return (
            s is not None
            and len(self.targets) == s.detection_count
            and len(self.threats) == s.threat_count
        )


async def command(link: MavlinkLink, request: CommandLong | CommandInt) -> int:
    for attempt in range(5):
        link.send_to_system(request.target_system, request.to_message(attempt))
        try:
            got = await link.recv_match(
                lambda r: (
                    r.message.get_type() == "COMMAND_ACK"
                    and r.message.get_srcSystem() == request.target_system
                    and r.message.command == request.command
                ),
                timeout_s=1.0,
            )
        except TimeoutError:
            continue
        return int(got.message.result)
    raise AssertionError(f"no ACK for command {request.command}")


async def collect(
    link: MavlinkLink, step: int, sysids: range, resend: list[PrivateMessage]
) -> dict[int, Collected]:
    """Every vehicle's report of `step`; resends the bundle (relays, tick) on silence."""
    got = {s: Collected() for s in sysids}
    async with asyncio.timeout(30):
        while not all(c.complete for c in got.values()):
            try:
                received = await link.recv_match(
                    lambda r: r.message.get_msgId() in encoding.PRIVATE_MESSAGE_IDS, timeout_s=1.0
                )
            except TimeoutError:
                for msg in resend:
                    link.broadcast(encoding.to_mavlink(msg))
                continue
            typed = encoding.from_mavlink(received.message)
            if getattr(typed, "step", None) != step or received.message.get_srcSystem() == 255:
                continue
            c = got[received.message.get_srcSystem()]
            if isinstance(typed, TargetDetection):
                c.targets[typed.target_id] = typed
            elif isinstance(typed, ThreatDetection):
                c.threats[typed.threat_id] = typed
            elif isinstance(typed, PlannerStatus):
                c.status = typed
            elif isinstance(typed, SquadronStatus):  # a process's vehicles, from its last
                for status in typed.statuses():
                    got[status.vehicle_id].status = status
    return got


async def lockstep(link: MavlinkLink, scenario: Scenario) -> MissionLog:
    geo = scenario_geo(scenario)
    n = scenario.uavs.count
    sysids = range(1, n + 1)
    start = MissionStart(
        mission_id=MISSION,
        seed=SEED,
        steps=scenario.steps,
        planner=Planner.HL_APF,
        scenario_hash=bytes.fromhex(scenario_hash(scenario)),
        uav_count=n,
        first_sysid=1,
    )
    priors = scenario_priors(scenario)
    bundle: list[PrivateMessage] = [start]
    for i, p in enumerate(priors):
        lat, lon = geo.km_to_latlon(*p.position_km)
        bundle.append(
            TargetPrior(
                mission_id=MISSION,
                target_id=p.target_id,
                index=i,
                count=len(priors),
                lat_deg=lat,
                lon_deg=lon,
                speed_m_s=p.speed_m_s,
                heading_rad=p.heading_rad,
                value=p.value,
            )
        )
    for sysid in sysids:  # ArduPlane's take-off: armed in TAKEOFF it climbs; then GUIDED
        assert await command(link, ardupilot.set_mode(sysid, ardupilot.PlaneMode.TAKEOFF)) == 0
        assert await command(link, ardupilot.arm(sysid)) == 0
        assert await command(link, ardupilot.set_mode(sysid, ardupilot.PlaneMode.GUIDED)) == 0
    log = MissionLog(scenario, Planner.HL_APF, SEED)
    fails = failure_schedule(scenario, SEED)
    failed: set[int] = set()
    tick = Tick(step=0, mission_id=MISSION, state_count=0, detection_count=0, threat_count=0)
    resend: list[PrivateMessage] = [*bundle, tick]
    for k in range(scenario.steps + 1):
        for u in fails.get(k, []):
            terminate = CommandLong(
                target_system=u + 1, target_component=1, command=185, param1=1.0
            )
            assert await command(link, terminate) == 0
            failed.add(u)
        for msg in resend:
            link.broadcast(encoding.to_mavlink(msg))
        got = await collect(link, k, sysids, resend)
        reports = []
        for sysid in sysids:
            c = got[sysid]
            s = c.status
            assert s is not None
            reports.append(
                StepReport(
                    uav=sysid - 1,
                    cell=(s.cell_x, s.cell_y),
                    heading=int(s.heading_sector),
                    alive=s.alive,
                    field_magnitude=s.field_magnitude,
                    assignment_state=s.assignment_state,
                    move_tier=-1 if s.move_tier is None else s.move_tier,
                    targets=tuple(
                        Sighting(
                            uav=sysid - 1,
                            target_id=t.target_id,
                            position_km=geo.latlon_to_km(t.lat_deg, t.lon_deg),
                        )
                        for t in c.targets.values()
                    ),
                    threats=tuple(
                        ThreatSighting(
                            uav=sysid - 1,
                            threat=ThreatSpec(
                                id=h.threat_id,
                                centre_km=geo.latlon_to_km(h.lat_deg, h.lon_deg),
                                radius_km=h.radius_m / 1000.0,
                            ),
                        )
                        for h in c.threats.values()
                    ),
                )
            )
        assignments = log.record_step(k, StepReports.of(reports))
        if k == scenario.steps:
            break
        goals = log.goal_cells()
        ordered = sorted(reports, key=lambda r: r.uav)
        relays: list[PrivateMessage] = list(
            swarm_states(
                mission_id=MISSION,
                step=k,
                cells=[r.cell for r in ordered],
                headings=[r.heading for r in ordered],
                alive=[r.alive for r in ordered],
                goals=[
                    None if goals[r.uav, 0] < 0 else (int(goals[r.uav, 0]), int(goals[r.uav, 1]))
                    for r in ordered
                ],
            )
        )
        found: dict[int, TargetDetection] = {}  # the contract: one per target, first in UAV order
        sensed: dict[int, ThreatDetection] = {}
        for sysid in sysids:
            if got[sysid].status is not None and got[sysid].status.alive:  # type: ignore[union-attr]
                for tid in sorted(got[sysid].targets):
                    found.setdefault(tid, got[sysid].targets[tid])
                for hid in sorted(got[sysid].threats):
                    sensed.setdefault(hid, got[sysid].threats[hid])
        relays.extend(found[t] for t in sorted(found))
        relays.extend(sensed[h] for h in sorted(sensed))
        for msg in relays:
            link.broadcast(encoding.to_mavlink(msg))
        for a in assignments:
            lat_e7, lon_e7 = geo.cell_to_e7(*a.centre_cell)
            go = ardupilot.do_reposition(
                a.uav_id + 1, lat_e7=lat_e7, lon_e7=lon_e7, alt_m=scenario.uavs.altitude_m
            )
            assert await command(link, go) == codec.mavlink_module().MAV_RESULT_ACCEPTED
        tick = Tick(
            step=k + 1,
            mission_id=MISSION,
            state_count=sum(isinstance(r, SwarmState) for r in relays),
            detection_count=sum(isinstance(r, TargetDetection) for r in relays),
            threat_count=sum(isinstance(r, ThreatDetection) for r in relays),
        )
        resend = [*relays, tick]
    assert failed
    return log


def test_networked_lockstep_equals_the_simulator() -> None:
    scenario = scenario_of_args()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "vehicles",
            "spawn",
            "-n",
            "3",
            "--per-process",
            "3",
            "--log-level",
            "warning",
            *SCENARIO_ARGS,
            "--gcs",
            f"udpout:127.0.0.1:{port}",
        ]
    )

    async def main() -> MissionLog:
        link = await open_link(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        async with link:
            seen: set[int] = set()
            async with asyncio.timeout(30):
                while seen != {1, 2, 3}:
                    got = await link.recv()
                    if got.message.get_type() == "HEARTBEAT":
                        seen.add(got.message.get_srcSystem())
            return await lockstep(link, scenario)

    try:
        log = asyncio.run(main())
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=15) == 0
    truth = target_tracks(scenario, draw_motion(scenario, SEED))
    networked = log.result(truth, 0.0).summary()
    expected = simulate(scenario, Planner.HL_APF, SEED).summary()
    assert networked == expected
    assert expected["assignments"] and expected["failures"]  # the run exercised both

"""The companion (`vehicles attach`) against scripted ArduPilot autopilots, in memory.

Every packet goes through the real codec: the companion packs, the scripted
autopilot and the stand-in ground station parse, and back. The autopilot is
scripted, not simulated, so each test says exactly what ArduPilot answers:
refusals first, silence, a position off the plan, a position outside the area.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from gcs.sim import simulate
from protocol import ardupilot, codec, encoding
from protocol.ardupilot import PlaneMode
from protocol.command import CommandInt, CommandLong
from protocol.geo import scenario_geo
from protocol.heading import sector_to_yaw_deg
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
from protocol.sansio import RetryPolicy
from scenarios import Scenario, load_scenario, scenario_hash
from scenarios.grid import sensed_threat
from scenarios.priors import scenario_priors
from scenarios.schema import start_cells
from scenarios.truth import draw_motion, target_tracks
from vehicles.companion.checks import Level
from vehicles.companion.config import CompanionConfig, DetectionSource
from vehicles.companion.core import Companion, Phase, Side
from vehicles.companion.speed import SpeedControl, SpeedLimits
from vehicles.companion.steering import guided_target
from vehicles.knowledge import NO_GOAL, Snapshot, SwarmKnowledge
from vehicles.mavlink.failsafe import FailsafeParams

GCS = (255, 190)
MISSION_ID = 4242
M = codec.mavlink_module()


def wire(msg: Any, sender: tuple[int, int]) -> Any:
    """``msg`` as its receiver parses it."""
    (parsed,) = codec.make_mavlink(0, 0).parse_buffer(codec.pack(codec.make_mavlink(*sender), msg))
    return parsed


def parse(data: bytes) -> list[Any]:
    return list(codec.make_mavlink(0, 0).parse_buffer(data) or [])


@dataclass
class Aircraft:
    """A scripted ArduPlane as the companion hears it: HEARTBEAT, position, answers."""

    scenario: Scenario
    sysid: int
    cell: tuple[int, int]
    heading: int | None = None
    mode: int = PlaneMode.GUIDED
    armed: bool = True
    autopilot: int = 3
    mav_type: int = 1
    fence: float | None = 1.0
    fix_type: int = 3
    """GPS_RAW_INT.fix_type (3: 3-D)."""
    ekf_healthy: bool = True
    """SYS_STATUS's AHRS health bit."""
    boot_ms: int = 0
    """time_boot_ms of its GLOBAL_POSITION_INT."""
    speeds: list[tuple[float, float, float]] = field(default_factory=list)
    """(speed type, speed, throttle) of every DO_CHANGE_SPEED received."""
    reposition_script: list[int | None] = field(default_factory=list)
    """Results for the next DO_REPOSITIONs (None: no answer); then ACCEPTED."""
    terminated: bool = False
    mute: bool = False
    """Answer nothing at all (an autopilot that ignores a companion)."""
    repositions: list[tuple[float, tuple[int, int]]] = field(default_factory=list)
    """(time, cell) of every DO_REPOSITION received."""
    guided: tuple[int, int] | None = None
    """The target it accepted last."""
    commands: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.geo = scenario_geo(self.scenario)

    def _msg(self, msg: Any) -> Any:
        return wire(msg, (self.sysid, 1))

    def heartbeat(self) -> Any:
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED * self.armed)
        status = M.MAV_STATE_FLIGHT_TERMINATION if self.terminated else M.MAV_STATE_ACTIVE
        return self._msg(
            M.MAVLink_heartbeat_message(self.mav_type, self.autopilot, base, self.mode, status, 3)
        )

    def gps(self) -> Any:
        lat, lon = self.geo.cell_to_e7(*self.cell)
        return self._msg(
            M.MAVLink_gps_raw_int_message(0, self.fix_type, lat, lon, 684_000, 100, 100, 0, 0, 10)
        )

    def sys_status(self) -> Any:
        ahrs = M.MAV_SYS_STATUS_AHRS
        health = ahrs if self.ekf_healthy else 0
        return self._msg(
            M.MAVLink_sys_status_message(ahrs, ahrs, health, 0, 12600, -1, 100, 0, 0, 0, 0, 0, 0)
        )

    def position(self) -> Any:
        lat, lon = self.geo.cell_to_e7(*self.cell)
        hdg = 65535 if self.heading is None else round(sector_to_yaw_deg(self.heading) * 100)
        return self._msg(
            M.MAVLink_global_position_int_message(
                self.boot_ms, lat, lon, 684_000, 100_000, 0, 0, 0, hdg
            )
        )

    def answer(self, data: bytes, now_s: float) -> list[Any]:
        out: list[Any] = []
        if self.mute:
            return out
        for msg in parse(data):
            if msg.get_type() not in ("COMMAND_LONG", "COMMAND_INT", "PARAM_REQUEST_READ"):
                continue
            if (msg.target_system, msg.target_component) != (self.sysid, 1):
                continue
            if msg.get_type() == "PARAM_REQUEST_READ":
                if self.fence is not None:
                    value = M.MAVLink_param_value_message(b"FENCE_ENABLE", self.fence, 2, 1, 0)
                    out.append(self._msg(value))
                continue
            self.commands.append(msg.command)
            result: int | None = M.MAV_RESULT_ACCEPTED
            after = []
            if msg.command == M.MAV_CMD_DO_REPOSITION:
                found = self.geo.e7_to_cell(msg.x, msg.y)
                cell = (found.ix, found.iy)
                self.repositions.append((now_s, cell))
                if self.reposition_script:
                    result = self.reposition_script.pop(0)
                if result == M.MAV_RESULT_ACCEPTED:
                    self.guided = cell
                assert not int(msg.param2) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
            elif msg.command == M.MAV_CMD_REQUEST_MESSAGE and msg.param1 == 148:
                caps = M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                version = M.MAVLink_autopilot_version_message(
                    caps, 0, 0, 0, 0, b"\0" * 8, b"\0" * 8, b"\0" * 8, 0, 0, 0
                )
                after.append(self._msg(version))
            elif msg.command == M.MAV_CMD_DO_FLIGHTTERMINATION:
                self.terminated = True
            elif msg.command == M.MAV_CMD_DO_CHANGE_SPEED:
                self.speeds.append((msg.param1, msg.param2, msg.param3))
            elif msg.command == M.MAV_CMD_DO_SET_MODE:
                self.mode = int(msg.param2)
            if result is None:
                continue
            ack = M.MAVLink_command_ack_message(
                command=msg.command,
                result=result,
                progress=0,
                result_param2=0,
                target_system=msg.get_srcSystem(),
                target_component=msg.get_srcComponent(),
            )
            out.extend([self._msg(ack), *after])
        return out


class Rig:
    """One companion, its scripted aircraft, and what it sent the ground station."""

    def __init__(self, aircraft: Aircraft, **config: Any) -> None:
        self.aircraft = aircraft
        self.now_s = 0.0
        self.companion = Companion(
            CompanionConfig(scenario=aircraft.scenario, **config), now_s=0.0, forward=True
        )
        self.to_gcs: list[Any] = []

    def _route(self, out: Any) -> None:
        for data in out.gcs:
            self.to_gcs.extend(parse(data))
        for data in out.autopilot:
            for reply in self.aircraft.answer(data, self.now_s):
                self.from_autopilot(reply)

    def from_autopilot(self, msg: Any) -> None:
        self._route(self.companion.receive(Side.AUTOPILOT, msg, self.now_s))

    def from_gcs(self, msg: Any) -> None:
        self._route(self.companion.receive(Side.GCS, wire(msg, GCS), self.now_s))

    def telemetry(self) -> None:
        self.from_autopilot(self.aircraft.heartbeat())
        self.from_autopilot(self.aircraft.gps())
        self.from_autopilot(self.aircraft.sys_status())
        self.from_autopilot(self.aircraft.position())

    def advance(self, dt_s: float) -> None:
        """Time passes; the companion's polls run at their deadlines."""
        end = self.now_s + dt_s
        for _ in range(100_000):
            deadline = self.companion.deadline_s
            if deadline is None or deadline > end:
                break
            self.now_s = max(self.now_s, deadline)
            self._route(self.companion.poll(self.now_s))
        self.now_s = end

    def start(self) -> None:
        self.telemetry()
        self.advance(0.5)
        assert self.companion.phase is Phase.READY, self.companion.findings

    def take(self, kind: str) -> list[Any]:
        """The companion's own messages of ``kind`` sent so far (and forget them)."""
        mine = [m for m in self.to_gcs if m.get_srcComponent() == 191 and m.get_type() == kind]
        self.to_gcs = [m for m in self.to_gcs if m not in mine]
        return mine

    def texts(self) -> list[str]:
        """The companion's STATUSTEXTs so far, chunks joined (and forget them)."""
        joined: list[str] = []
        for m in self.take("STATUSTEXT"):
            text = m.text if isinstance(m.text, str) else m.text.decode()
            if m.id and m.chunk_seq:
                joined[-1] += text
            else:
                joined.append(text)
        return joined

    def reports(self) -> list[PrivateMessage]:
        out = []
        for m in list(self.to_gcs):
            if m.get_srcComponent() == 191 and m.get_msgId() in encoding.PRIVATE_MESSAGE_IDS:
                typed = encoding.from_mavlink(m)
                assert typed is not None
                out.append(typed)
                self.to_gcs.remove(m)
        return out


def one_uav(**extra: Any) -> Scenario:
    return load_scenario("paper", uavs=1, steps=30, **extra)


def announce(rigs: list[Rig], scenario: Scenario, seed: int = 0) -> None:
    start = MissionStart(
        mission_id=MISSION_ID,
        seed=seed,
        steps=scenario.steps,
        planner=Planner.HL_APF,
        scenario_hash=bytes.fromhex(scenario_hash(scenario)),
        uav_count=scenario.uavs.count,
        first_sysid=1,
    )
    geo = scenario_geo(scenario)
    priors = scenario_priors(scenario)
    for rig in rigs:
        rig.from_gcs(encoding.to_mavlink(start))
        assert rig.texts() == [f"HLAPF: mission {MISSION_ID} accepted"]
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
            rig.from_gcs(encoding.to_mavlink(prior))


def tick(step: int, relays: list[PrivateMessage]) -> Tick:
    return Tick(
        step=step,
        mission_id=MISSION_ID,
        state_count=sum(isinstance(r, SwarmState) for r in relays),
        detection_count=sum(isinstance(r, TargetDetection) for r in relays),
        threat_count=sum(isinstance(r, ThreatDetection) for r in relays),
    )


def relays_of(reports: list[PrivateMessage]) -> list[PrivateMessage]:
    """What a ground station relays of one step's reports: positions, then sightings."""
    statuses = sorted(
        (r for r in reports if isinstance(r, PlannerStatus)), key=lambda r: r.vehicle_id
    )
    out: list[PrivateMessage] = list(
        swarm_states(
            mission_id=MISSION_ID,
            step=statuses[0].step,
            cells=[(s.cell_x, s.cell_y) for s in statuses],
            headings=[s.heading_sector for s in statuses],
            alive=[s.alive for s in statuses],
            goals=[None] * len(statuses),
        )
    )
    return out + [r for r in reports if isinstance(r, TargetDetection | ThreatDetection)]


def run_step(rig: Rig, step: int, relays: list[PrivateMessage]) -> list[PrivateMessage]:
    for relay in relays:
        rig.from_gcs(encoding.to_mavlink(relay))
    rig.from_gcs(encoding.to_mavlink(tick(step, relays)))
    return rig.reports()


def status_of(reports: list[PrivateMessage]) -> PlannerStatus:
    *_, status = reports
    assert isinstance(status, PlannerStatus)
    return status


def follow(rig: Rig, status: PlannerStatus) -> None:
    """The aircraft flew exactly where the plan said (and says so)."""
    rig.aircraft.cell = (status.cell_x, status.cell_y)
    rig.aircraft.heading = status.heading_sector
    rig.telemetry()


def held(rig: Rig, status0: PlannerStatus) -> None:
    """Step 0 makes no move: the aircraft is steered over its start cell (then forgotten)."""
    assert [cell for _, cell in rig.aircraft.repositions] == [(status0.cell_x, status0.cell_y)]
    rig.aircraft.repositions.clear()
    rig.texts()


def start_cell(scenario: Scenario, u: int = 0) -> tuple[int, int]:
    cell = start_cells(scenario)[u]
    return int(cell[0]), int(cell[1])


def started(scenario: Scenario, *, config: dict[str, Any] | None = None, **aircraft: Any) -> Rig:
    rig = Rig(Aircraft(scenario, 1, start_cell(scenario), **aircraft), **(config or {}))
    rig.start()
    announce([rig], scenario)
    return rig


# --- the planning is the simulated vehicle's --------------------------------------------------


def test_a_companion_whose_aircraft_follows_the_plan_moves_as_the_simulator() -> None:
    """Four companions, each beside its scripted aircraft, in lockstep with a stand-in GCS.

    The aircraft fly exactly where they are steered, so every step must be the
    simulator's: the same lockstep planner decides it (docs/lockstep.md).
    """
    scenario = load_scenario(
        "paper", uavs=4, steps=40, overrides=["cs.activation_remaining_targets=12"]
    )
    seed = 3
    result = simulate(scenario, Planner.HL_APF, seed)
    assert result.assignments  # the cloud server takes part
    geo = scenario_geo(scenario)
    rigs = [Rig(Aircraft(scenario, u + 1, start_cell(scenario, u))) for u in range(4)]
    for rig in rigs:
        rig.start()
    announce(rigs, scenario, seed)
    relays: list[PrivateMessage] = []
    found: set[int] = set()
    for k in range(scenario.steps + 1):
        reports = [run_step(rig, k, relays) for rig in rigs]
        for u, (rig, report) in enumerate(zip(rigs, reports, strict=True)):
            status = status_of(report)
            assert (status.step, status.vehicle_id) == (k, u + 1)
            assert (status.cell_x, status.cell_y) == tuple(result.uav_cells[k, u]), (k, u)
            seen = {r.target_id for r in report if isinstance(r, TargetDetection)}
            first = {d.target_id for d in result.detections if d.step == k and d.uav == u}
            assert first <= seen, (k, u)
            found |= seen
            planner = rig.companion.planner
            assert planner is not None and planner.run is not None
            if k > 0:  # steered beyond the planned cell, and the autopilot accepted it
                cell = (status.cell_x, status.cell_y)
                goal = guided_target(
                    scenario, planner.run.knowledge, cell, status.heading_sector, 1
                )
                assert rig.aircraft.guided == goal == rig.aircraft.repositions[-1][1], (k, u)
            follow(rig, status)
        relays = relays_of([r for report in reports for r in report])
        for a in (a for a in result.assignments if a.step == k):
            lat_e7, lon_e7 = geo.cell_to_e7(*a.centre_cell)
            request = ardupilot.do_reposition(
                a.uav_id + 1, lat_e7=lat_e7, lon_e7=lon_e7, alt_m=100.0, target_component=191
            )
            rigs[a.uav_id].from_gcs(request.to_message())
            (ack,) = rigs[a.uav_id].take("COMMAND_ACK")
            assert ack.result == M.MAV_RESULT_ACCEPTED
    assert found == set(result.found_step)
    assert sum(r.companion.stats.assignments for r in rigs) == len(
        [a for a in result.assignments if a.step < scenario.steps]
    )


# --- steering: refusals are retried or reported, never assumed -------------------------------


def test_a_refused_target_is_retried_with_back_off_until_the_autopilot_accepts_it() -> None:
    scenario = one_uav()
    rig = started(scenario, mode=PlaneMode.MANUAL, armed=False)
    craft = rig.aircraft
    status0 = status_of(run_step(rig, 0, []))
    held(rig, status0)
    craft.reposition_script = [M.MAV_RESULT_FAILED, M.MAV_RESULT_FAILED]
    follow(rig, status0)
    status1 = status_of(run_step(rig, 1, relays_of([status0])))
    steering = rig.companion.steering
    assert steering is not None
    cell1 = (status1.cell_x, status1.cell_y)
    want = guided_target(scenario, None, cell1, status1.heading_sector, 1)
    assert steering.target == want and len(craft.repositions) == 1
    assert steering.accepted != want  # refused: not assumed done
    x, y = want
    assert rig.texts() == [f"Target {x},{y}: FAILED (MANUAL, disarmed), retrying"]
    rig.advance(0.2)
    assert len(craft.repositions) == 1  # the back-off: 0.25 s after the refusal
    rig.advance(0.1)
    assert len(craft.repositions) == 2 and steering.accepted != want
    assert rig.texts() == []  # a run of refusals is said once
    craft.mode, craft.armed = PlaneMode.GUIDED, True  # the ground station's set-up, say
    rig.telemetry()
    rig.advance(0.5)  # the next retry waits twice as long
    assert len(craft.repositions) == 3 and [c for _, c in craft.repositions] == [want] * 3
    gaps = np.diff([t for t, _ in craft.repositions])
    assert gaps[1] > gaps[0] * 1.5  # backing off
    assert steering.accepted == want and craft.guided == want
    assert rig.texts() == [f"Target {x},{y} accepted after 2 refusal(s)"]


def test_an_unanswered_target_is_resent_then_retried_and_a_denied_one_is_reported() -> None:
    scenario = one_uav()
    rig = started(scenario)
    craft = rig.aircraft
    status0 = status_of(run_step(rig, 0, []))
    held(rig, status0)
    craft.reposition_script = [None, None, None, None, M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_DENIED]
    follow(rig, status0)
    status1 = status_of(run_step(rig, 1, relays_of([status0])))
    steering = rig.companion.steering
    assert steering is not None
    rig.advance(3.5)  # 4 silent attempts (0.25, 0.5, 1, 1 s), TIMED_OUT, a retry accepted
    assert len(craft.repositions) == 5 and steering.accepted == steering.target
    timed_out, accepted = rig.texts()
    assert timed_out.endswith(": TIMED_OUT (GUIDED, armed), retrying")
    assert accepted.endswith(" accepted after 1 refusal(s)")
    follow(rig, status1)
    run_step(rig, 2, relays_of([status1]))  # a new target, which the autopilot denies
    assert len(craft.repositions) == 6
    assert steering.accepted != steering.target  # the aircraft flies the old one
    (text,) = rig.texts()
    assert "DENIED (GUIDED, armed), not retried" in text
    rig.advance(5.0)
    assert len(craft.repositions) == 6  # a target the autopilot will not fly is not pressed


def test_flight_termination_makes_the_uav_not_alive_and_stops_the_steering() -> None:
    scenario = one_uav()
    rig = started(scenario)
    status0 = status_of(run_step(rig, 0, []))
    follow(rig, status0)
    status1 = status_of(run_step(rig, 1, relays_of([status0])))
    terminate = CommandLong(
        target_system=1, target_component=1, command=M.MAV_CMD_DO_FLIGHTTERMINATION, param1=1
    )
    rig.from_gcs(terminate.to_message())  # the ground station's, to the autopilot: forwarded
    assert rig.aircraft.commands[-1] == M.MAV_CMD_DO_FLIGHTTERMINATION
    rig.telemetry()  # its HEARTBEAT now says MAV_STATE_FLIGHT_TERMINATION
    sent = len(rig.aircraft.repositions)
    status2 = status_of(run_step(rig, 2, relays_of([status1])))
    assert not status2.alive and len(rig.aircraft.repositions) == sent


# --- the ground station's assignment, and the position ----------------------------------------


def test_the_assignment_is_a_do_reposition_to_the_companion_acknowledged_by_it() -> None:
    scenario = one_uav()
    rig = started(scenario)
    run_step(rig, 0, [])
    geo = scenario_geo(scenario)
    lat_e7, lon_e7 = geo.cell_to_e7(40, 50)
    go = ardupilot.do_reposition(1, lat_e7=lat_e7, lon_e7=lon_e7, alt_m=100, target_component=191)
    rig.from_gcs(go.to_message())
    (ack,) = rig.take("COMMAND_ACK")
    assert (ack.command, ack.result) == (M.MAV_CMD_DO_REPOSITION, M.MAV_RESULT_ACCEPTED)
    assert (ack.target_system, ack.target_component) == GCS
    # the companion's, not forwarded to the autopilot (which only holds over its start cell)
    assert [cell for _, cell in rig.aircraft.repositions] == [start_cell(scenario)]
    run = rig.companion.planner.run if rig.companion.planner else None
    assert run is not None and np.allclose(run.only.centre_km, geo.cell_to_km(40, 50))
    outside = CommandInt(
        target_system=1,
        target_component=191,
        command=M.MAV_CMD_DO_REPOSITION,
        frame=6,
        x=lat_e7 - 20_000_000,
        y=lon_e7,
        z=100,
    )
    rig.from_gcs(outside.to_message())
    (ack,) = rig.take("COMMAND_ACK")
    assert ack.result == M.MAV_RESULT_DENIED
    rig.from_gcs(ardupilot.arm(1, target_component=191).to_message())
    (ack,) = rig.take("COMMAND_ACK")
    assert ack.result == M.MAV_RESULT_UNSUPPORTED  # the autopilot's commands are not ours
    rig.from_gcs(ardupilot.arm(1).to_message())
    assert rig.take("COMMAND_ACK") == []  # to the autopilot: forwarded, answered by it
    assert rig.aircraft.commands[-1] == M.MAV_CMD_COMPONENT_ARM_DISARM


def test_an_aircraft_off_the_plan_is_reported_where_it_is_and_planned_from_there() -> None:
    scenario = one_uav()
    rig = started(scenario)
    status0 = status_of(run_step(rig, 0, []))
    assert (status0.cell_x, status0.cell_y) == rig.aircraft.cell  # on its start cell
    follow(rig, status0)
    status1 = status_of(run_step(rig, 1, relays_of([status0])))
    assert status1.move_tier is not None
    planned = (status1.cell_x, status1.cell_y)
    rig.aircraft.cell = (planned[0] + 1, planned[1])  # one cell off: still on the plan
    rig.telemetry()
    status2 = status_of(run_step(rig, 2, relays_of([status1])))
    assert status2.move_tier is not None
    rig.aircraft.cell = (status2.cell_x + 4, status2.cell_y + 3)  # blown off course
    rig.aircraft.heading = 4  # flying west
    rig.telemetry()
    status3 = status_of(run_step(rig, 3, relays_of([status2])))
    assert (status3.cell_x, status3.cell_y) == rig.aircraft.cell and status3.heading_sector == 4
    assert status3.move_tier is None and status3.field_magnitude == 0.0  # no move this step
    follow(rig, status3)
    status4 = status_of(run_step(rig, 4, relays_of([status3])))
    moved = max(abs(status4.cell_x - status3.cell_x), abs(status4.cell_y - status3.cell_y))
    assert moved == 1 and status4.move_tier is not None  # planned on from the aircraft
    assert rig.companion.hooks.fixes == 1


def test_a_missed_tick_is_caught_up_in_real_time() -> None:
    scenario = one_uav()
    rig = started(scenario)
    status0 = status_of(run_step(rig, 0, []))
    follow(rig, status0)
    status1 = status_of(run_step(rig, 1, relays_of([status0])))
    follow(rig, status1)
    relays1 = relays_of([status1])
    for relay in relays1:  # the relays of step 1 arrive, tick 2 is lost
        rig.from_gcs(encoding.to_mavlink(relay))
    (stale,) = swarm_states(  # the ground station records it where it last reported
        mission_id=MISSION_ID,
        step=2,
        cells=[(status1.cell_x, status1.cell_y)],
        headings=[status1.heading_sector],
        alive=[True],
        goals=[None],
    )
    status3 = status_of(run_step(rig, 3, [stale]))
    assert status3.step == 3
    assert max(abs(status3.cell_x - status1.cell_x), abs(status3.cell_y - status1.cell_y)) == 1
    follow(rig, status3)
    status4 = status_of(run_step(rig, 4, relays_of([status3])))
    assert status4.step == 4


# --- detections ---------------------------------------------------------------------------


def test_payload_detections_are_reported_until_the_swarm_holds_them() -> None:
    scenario = one_uav()
    rig = started(scenario, config={"detections": DetectionSource.PAYLOAD})
    assert rig.companion.config.detections is DetectionSource.PAYLOAD
    status0 = status_of(run_step(rig, 0, []))
    follow(rig, status0)
    seen = TargetDetection(
        mission_id=0, step=0, vehicle_id=1, target_id=17, lat_deg=-35.0, lon_deg=149.5
    )
    rig.from_autopilot(wire(encoding.to_mavlink(seen), (1, 100)))  # a camera computer's
    report1 = run_step(rig, 1, relays_of([status0]))
    status1 = status_of(report1)
    (target,) = [r for r in report1 if isinstance(r, TargetDetection)]
    assert (target.mission_id, target.step, target.vehicle_id) == (MISSION_ID, 1, 1)
    assert (target.target_id, target.lat_deg, target.lon_deg) == (17, -35.0, 149.5)
    assert status1.detection_count == 1
    follow(rig, status1)
    report2 = run_step(rig, 2, relays_of([status1]))  # lost by the ground station: again
    assert [r.target_id for r in report2 if isinstance(r, TargetDetection)] == [17]
    follow(rig, status_of(report2))
    report3 = run_step(rig, 3, relays_of(report2))  # relayed: the swarm holds it
    assert status_of(report3).detection_count == 0


def test_truth_detections_are_sensed_where_the_aircraft_is() -> None:
    scenario = one_uav()
    rig = started(scenario)
    motion = draw_motion(scenario, 0)
    target_km = target_tracks(scenario, motion)[0, 0]  # target 0 at step 0
    found = scenario_geo(scenario).km_to_cell(float(target_km[0]), float(target_km[1]))
    rig.aircraft.cell = (found.ix, found.iy)  # the aircraft is over it, far off the plan
    rig.telemetry()
    report0 = run_step(rig, 0, [])
    assert int(motion.ids[0]) in {r.target_id for r in report0 if isinstance(r, TargetDetection)}
    assert (status_of(report0).cell_x, status_of(report0).cell_y) == rig.aircraft.cell


# --- start checks ---------------------------------------------------------------------------


def test_the_start_checks_pass_and_say_what_they_found() -> None:
    rig = started(one_uav(), mode=PlaneMode.LOITER, armed=True)
    texts = [f.text for f in rig.companion.findings]
    assert any("ArduPilot plane, system id 1" in t for t in texts)
    assert any(t.startswith("FENCE_ENABLE=1") for t in texts)
    assert any(t.startswith("mode LOITER, armed") for t in texts)
    assert M.MAV_CMD_SET_MESSAGE_INTERVAL in rig.aircraft.commands


@pytest.mark.parametrize(
    "aircraft,error",
    [
        ({"autopilot": 12}, "autopilot type 12 is not ArduPilot"),  # PX4
        ({"mav_type": 2}, "vehicle type 2 is not a plane"),  # a quadrotor
        ({"cell": None}, "outside the scenario's area"),
    ],
)
def test_the_start_checks_stop_a_companion_that_cannot_fly(
    aircraft: dict[str, Any], error: str
) -> None:
    scenario = one_uav()
    kinds = {k: v for k, v in aircraft.items() if k != "cell"}
    craft = Aircraft(scenario, 5, start_cell(scenario), **kinds)
    rig = Rig(craft)
    rig.from_autopilot(craft.heartbeat())
    rig.from_autopilot(craft.gps())
    rig.from_autopilot(craft.sys_status())
    if "cell" in aircraft:  # 20 km south of the area
        lat, lon = scenario_geo(scenario).km_to_latlon(50.0, -20.0)
        rig.from_autopilot(
            craft._msg(
                M.MAVLink_global_position_int_message(
                    0, round(lat * 1e7), round(lon * 1e7), 0, 0, 0, 0, 0, 65535
                )
            )
        )
    else:
        rig.from_autopilot(craft.position())
    rig.advance(11.0)
    assert rig.companion.phase is Phase.FAILED
    errors = [f.text for f in rig.companion.findings if f.level is Level.ERROR]
    assert any(error in t for t in errors), errors
    assert any(error in t for t in rig.texts())  # told to the ground station too


def test_a_silent_autopilot_is_judged_once_its_requests_time_out_and_a_sysid_is_kept() -> None:
    scenario = one_uav()
    other = Aircraft(scenario, 9, start_cell(scenario))
    mine = Aircraft(scenario, 4, start_cell(scenario), mute=True)
    rig = Rig(mine, sysid=4)
    rig.from_autopilot(other.heartbeat())  # another aircraft on a shared link
    assert rig.companion.phase is Phase.WAITING
    rig.telemetry()
    assert rig.companion.phase is Phase.CHECKING and rig.companion.view.component == 1
    rig.advance(2.5)
    assert rig.companion.phase is Phase.CHECKING  # still asking (3 s for FENCE_ENABLE)
    rig.advance(1.0)
    assert rig.companion.phase is Phase.READY  # nothing it relies on is missing
    warnings = [f.text for f in rig.companion.findings if f.level is Level.WARNING]
    assert len(warnings) == 3
    assert "no AUTOPILOT_VERSION" in warnings[0] and "rate not set (TIMED_OUT)" in warnings[1]
    assert warnings[2] == "no FENCE_ENABLE parameter: the autopilot's geofence is unknown"


def test_the_guided_target_stops_at_the_edge_and_before_a_known_threat() -> None:
    scenario = one_uav()
    assert guided_target(scenario, None, (10, 10), 0, 2) == (12, 10)
    assert guided_target(scenario, None, (99, 10), 0, 2) == (99, 10)  # the east edge
    assert guided_target(scenario, None, (0, 0), 5, 1) == (0, 0)  # the south-west corner
    knowledge = SwarmKnowledge(scenario, 1, ())
    threat = scenario.threats[0]
    knowledge.absorb(
        Snapshot(
            step=0,
            cells=np.array([[0, 0]]),
            headings=np.array([2]),
            alive=np.array([True]),
            goal_cells=np.array([[NO_GOAL, NO_GOAL]]),
            threats=(sensed_threat(threat.id, threat.centre_km, threat.radius_km),),
        )
    )
    blocked = knowledge.obstacles()[0]
    row = int(threat.centre_km[1] / scenario.area.cell_km_y)
    first = int(np.flatnonzero(blocked[:, row])[0])
    assert guided_target(scenario, knowledge, (first - 3, row), 0, 5) == (first - 1, row)


# --- issue 20: waiting for the aircraft, assignments once, the airspeed per step -------------

POLICY = RetryPolicy(timeout_s=0.25, backoff=2.0, max_timeout_s=1.0, max_attempts=4)


def null_island(craft: Aircraft) -> object:
    """ArduPlane's GLOBAL_POSITION_INT before its EKF has an origin: near 0, 0."""
    return craft._msg(M.MAVLink_global_position_int_message(0, 3000, -700, 0, 0, 0, 0, 0, 65535))


def test_a_position_before_the_fix_is_not_judged_and_the_wait_is_said() -> None:
    scenario = one_uav()
    craft = Aircraft(scenario, 1, start_cell(scenario), fix_type=1, ekf_healthy=False)
    rig = Rig(craft, progress_period_s=5.0, ready_timeout_s=60.0)
    rig.from_autopilot(craft.heartbeat())
    rig.from_autopilot(craft.gps())
    rig.from_autopilot(craft.sys_status())
    rig.from_autopilot(null_island(craft))
    rig.advance(12.0)  # beyond the 10 s of the requests: still waiting, not failed
    assert rig.companion.phase is Phase.CHECKING
    said = [t for t in rig.texts() if "waited" in t]
    assert len(said) == 2 and "3-D GPS fix (fix type 1)" in said[0] and "healthy EKF" in said[0]
    craft.fix_type, craft.ekf_healthy = 3, True
    rig.from_autopilot(craft.gps())
    rig.from_autopilot(craft.sys_status())
    assert rig.companion.phase is Phase.CHECKING  # the last position came before the fix
    rig.from_autopilot(craft.position())
    rig.advance(0.1)
    assert rig.companion.phase is Phase.READY, rig.companion.findings


def test_no_fix_within_the_bound_is_one_clear_error() -> None:
    scenario = one_uav()
    craft = Aircraft(scenario, 1, start_cell(scenario), fix_type=0)
    rig = Rig(craft, ready_timeout_s=30.0)
    rig.telemetry()
    rig.advance(29.0)
    assert rig.companion.phase is Phase.CHECKING
    rig.advance(2.0)
    assert rig.companion.phase is Phase.FAILED
    (error,) = [f.text for f in rig.companion.findings if f.level is Level.ERROR]
    assert error.startswith("not ready after 30 s: no 3-D GPS fix (fix type 0)")


def test_a_resent_assignment_is_acknowledged_and_counted_once() -> None:
    scenario = one_uav()
    rig = started(scenario)
    run_step(rig, 0, [])
    lat_e7, lon_e7 = scenario_geo(scenario).cell_to_e7(40, 50)
    go = ardupilot.do_reposition(1, lat_e7=lat_e7, lon_e7=lon_e7, alt_m=100, target_component=191)
    for _ in range(3):  # the ground station resends while the acknowledgement is on its way
        rig.from_gcs(go.to_message())
    acks = rig.take("COMMAND_ACK")
    assert [a.result for a in acks] == [M.MAV_RESULT_ACCEPTED] * 3
    assert all((a.target_system, a.target_component) == GCS for a in acks)
    stats = rig.companion.stats
    assert (stats.assignments, stats.resent_assignments) == (1, 2)


def test_each_step_asks_the_airspeed_that_flies_it_in_dt() -> None:
    scenario = one_uav()
    rig = started(scenario)
    craft = rig.aircraft
    report = run_step(rig, 0, [])
    follow(rig, status_of(report))
    planned = status_of(run_step(rig, 1, relays_of(report)))
    cells = math.hypot(planned.cell_x - craft.cell[0], planned.cell_y - craft.cell[1])
    assert cells in (1.0, math.sqrt(2.0))
    kind, speed_m_s, throttle = craft.speeds[-1]
    assert (kind, throttle) == (0, -1)  # airspeed; the throttle left alone
    assert speed_m_s == pytest.approx(scenario.uavs.speed_m_s * cells, abs=0.1)
    # the same position half a step later by the autopilot's clock: behind, so faster
    craft.boot_ms += round(scenario.dt_s * 500)
    rig.telemetry()
    left_s = scenario.dt_s / 2
    want = min(1.5 * scenario.uavs.speed_m_s, 1000.0 * scenario.area.cell_km_x * cells / left_s)
    assert craft.speeds[-1][1] == pytest.approx(want, abs=0.1)


def test_a_diagonal_step_is_flown_faster_within_the_limits() -> None:
    limits = SpeedLimits(min_m_s=10.0, max_m_s=30.0)
    control = SpeedControl(
        sysid=1, autopilot_component=1, source_component=191, limits=limits, ack_policy=POLICY
    )
    control.step((1.5, 1.5), boot_s=100.0, dt_s=50.0)
    (send,) = control.position((0.5, 0.5), boot_s=100.0, now_s=0.0)
    assert send.message.param2 == pytest.approx(28.3)  # 1414 m in 50 s
    assert control.position((0.6, 0.6), boot_s=105.0, now_s=0.0) == []  # not due yet
    (late,) = control.position((0.6, 0.6), boot_s=130.0, now_s=0.0)
    assert late.message.param2 == 30.0  # 1273 m in 20 s: as fast as allowed
    control.step((1.5, 2.5), boot_s=150.0, dt_s=50.0)
    (slow,) = control.position((1.5, 2.4), boot_s=150.0, now_s=0.0)
    assert slow.message.param2 == 10.0  # 100 m left: as slow as allowed


def silent_ground_station(rig: Rig, seconds: float) -> None:
    """Time passes with the autopilot's telemetry (1 Hz) and nothing from the ground station."""
    for _ in range(int(seconds * 2)):
        rig.advance(0.5)
        rig.telemetry()


def test_a_silent_ground_station_puts_the_autopilot_in_circle_then_rtl() -> None:
    s = one_uav()
    rig = started(s, config={"failsafe": FailsafeParams(short_timeout_s=2.0, long_timeout_s=6.0)})
    rig.from_gcs(ardupilot.gcs_heartbeat())
    status0 = status_of(run_step(rig, 0, []))
    held(rig, status0)
    silent_ground_station(rig, 2.5)
    assert rig.aircraft.mode == PlaneMode.CIRCLE
    assert rig.texts() == ["GCS Short Failsafe: switched to CIRCLE"]
    assert rig.companion.planner is not None and rig.companion.planner.active  # held
    silent_ground_station(rig, 4.0)
    assert rig.aircraft.mode == PlaneMode.RTL
    assert rig.texts() == ["GCS Failsafe On: RTL"]
    assert not rig.companion.planner.active  # given up: a returning ground station is told
    rig.from_gcs(ardupilot.gcs_heartbeat())
    assert rig.texts() == ["GCS Failsafe Off"] and rig.aircraft.mode == PlaneMode.RTL
    assert M.MAV_CMD_DO_SET_MODE in rig.aircraft.commands


def test_the_ground_station_back_in_time_gets_guided_back_and_the_steps_steer_again() -> None:
    s = one_uav()
    rig = started(s, config={"failsafe": FailsafeParams(short_timeout_s=2.0, long_timeout_s=6.0)})
    rig.from_gcs(ardupilot.gcs_heartbeat())
    status0 = status_of(run_step(rig, 0, []))
    held(rig, status0)
    silent_ground_station(rig, 3.0)
    assert rig.aircraft.mode == PlaneMode.CIRCLE
    rig.texts()
    rig.from_gcs(ardupilot.gcs_heartbeat())
    rig.telemetry()
    assert rig.aircraft.mode == PlaneMode.GUIDED
    assert rig.texts() == ["GCS Short Failsafe Cleared: GUIDED restored"]
    rig.aircraft.repositions.clear()
    status1 = status_of(run_step(rig, 1, relays_of([status0])))
    assert status1.step == 1 and len(rig.aircraft.repositions) == 1  # steered again


def test_no_gcs_failsafe_leaves_the_autopilot_alone() -> None:
    s = one_uav()
    rig = started(s, config={"failsafe": FailsafeParams(enabled=0)})
    rig.from_gcs(ardupilot.gcs_heartbeat())
    silent_ground_station(rig, 70.0)
    assert rig.aircraft.mode == PlaneMode.GUIDED
    assert M.MAV_CMD_DO_SET_MODE not in rig.aircraft.commands

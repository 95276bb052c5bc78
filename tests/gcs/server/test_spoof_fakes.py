"""The ground station against rogues and broken vehicles, over real loopback sockets.

A rogue that claims a system id first, a flood of hostile datagrams with the
mission's own id, a vehicle that heartbeats but never reports or never
acknowledges its assignment, a vehicle that reports a target the scenario does
not have: none of them crashes or hangs `serve`; the rogue changes nothing,
the broken vehicle alone leaves the mission, and each is counted.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import random
import socket
from collections.abc import Awaitable
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from serve_fakes import FakeVehicle, Flown, fly, simulated
from wirefuzz import WireFuzzer

from gcs.server.errors import DiscoveryTimeoutError
from gcs.server.flight import Flight
from gcs.server.roster import DropReason
from gcs.server.serve import refused_counts
from protocol import ardupilot, codec, encoding
from protocol.messages import PlannerStatus, PrivateMessage, SquadronStatus, TargetDetection
from protocol.states import AssignmentState, Planner
from scenarios import load_scenario
from vehicles.mavlink.lockstep import StatusText

pytestmark = [pytest.mark.fuzz, pytest.mark.integration, pytest.mark.timeout(90)]


def run(coro: Awaitable[Flown]) -> Flown:
    async def bounded() -> Flown:
        return await asyncio.wait_for(coro, timeout=60)

    return asyncio.run(bounded())


def heartbeat_as(sysid: int) -> bytes:
    beat = ardupilot.vehicle_heartbeat(ardupilot.PlaneMode.GUIDED, armed=False)
    return codec.pack(codec.make_mavlink(sysid, 1), beat)


class AtStep:
    def __init__(self, step: int, action: Any) -> None:
        self.step, self.action = step, action

    async def step_done(self, step: int, flight: Flight) -> None:
        if step == self.step:
            result = self.action(flight)
            if asyncio.iscoroutine(result):
                await result


def test_a_rogue_that_claims_a_system_id_first_does_not_lock_the_vehicle_out() -> None:
    s = load_scenario("paper", uavs=3, steps=20)
    rogue = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def claim(port: int) -> None:  # before any vehicle starts
        for _ in range(3):
            rogue.sendto(heartbeat_as(2), ("127.0.0.1", port))

    try:
        flown = run(fly(s, Planner.IAPF, 4, on_port=claim, link_timeout_s=0.6))
    finally:
        rogue.close()
    assert flown.summary == simulated(s, Planner.IAPF, 4)
    assert flown.outcome.vehicles[2] == flown.fleet[1].link.local_address  # type: ignore[union-attr]


def test_a_system_id_claimed_from_two_live_addresses_is_not_flown() -> None:
    s = load_scenario("paper", uavs=2, steps=10)
    rogue = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    async def keep_claiming(port: int) -> None:
        while True:
            rogue.sendto(heartbeat_as(1), ("127.0.0.1", port))
            await asyncio.sleep(0.1)

    tasks: list[asyncio.Task[None]] = []

    def claim(port: int) -> None:
        tasks.append(asyncio.get_running_loop().create_task(keep_claiming(port)))

    try:
        with pytest.raises(DiscoveryTimeoutError, match="heartbeating from two addresses: 1"):
            run(fly(s, Planner.IAPF, 0, on_port=claim, link_timeout_s=0.5, discovery_timeout_s=2.0))
    finally:
        rogue.close()


class Mute(FakeVehicle):
    """Heartbeats throughout, but stops reporting from `step`."""

    def __init__(self, *args: Any, step: int, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.mute_from = step

    def _emit(self, out: list[PrivateMessage | StatusText]) -> None:
        if self.ran_step < self.mute_from:
            super()._emit(out)


def test_a_vehicle_that_heartbeats_but_never_reports_is_lost_after_the_report_timeout() -> None:
    s = load_scenario("paper", uavs=3, steps=15)
    mute = Mute(s, 2, step=5)
    flown = run(fly(s, Planner.IAPF, 1, fleet_uavs=[0, 1], extra=[mute], report_timeout_s=0.5))
    (out,) = flown.outcome.dropouts
    assert (out.uav, out.step, out.reason) == (2, 5, DropReason.LOST)
    assert out.detail == "no complete report of step 5 within 0.5 s"
    summary = json.loads(flown.summary)
    assert summary["failures"] == [{"uav": 2, "step": 5}]
    assert summary["curves"]["alive"][-1] == 2


class Unacknowledging(FakeVehicle):
    """Never acknowledges DO_REPOSITION (its other commands are fine)."""

    def _command(self, msg: Any) -> None:
        if msg.command != codec.mavlink_module().MAV_CMD_DO_REPOSITION:
            super()._command(msg)


def test_a_vehicle_that_never_acknowledges_its_assignment_cannot_hang_the_mission() -> None:
    s = load_scenario("paper", uavs=4, steps=40, overrides=["cs.use_activation=false"])
    fleet = [0, 1, 2]
    deaf = Unacknowledging(s, 3)
    flown = run(
        fly(
            s,
            Planner.HL_APF,
            3,
            fleet_uavs=fleet,
            extra=[deaf],
            report_timeout_s=0.5,
            command_policy=_fast_commands(),
        )
    )
    lost = [d for d in flown.outcome.dropouts if d.uav == 3]
    assert lost and lost[0].reason is DropReason.LOST
    assert "no acknowledgement of DO_REPOSITION" in lost[0].detail


class LateAcknowledging(FakeVehicle):
    """Acknowledges DO_REPOSITION `delay_s` late and never applies it itself; says which steps
    it ran with an assignment unacknowledged."""

    def __init__(self, *args: Any, delay_s: float, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.delay_s = delay_s
        self.unacknowledged = 0
        self.ran_unacknowledged: list[int] = []

    def _command(self, msg: Any) -> None:
        m = codec.mavlink_module()
        if msg.command != m.MAV_CMD_DO_REPOSITION:
            super()._command(msg)
            return
        self.commands.append("reposition")
        self.unacknowledged += 1

        def acknowledge() -> None:
            self.unacknowledged -= 1
            self._send(
                m.MAVLink_command_ack_message(
                    command=msg.command,
                    result=m.MAV_RESULT_ACCEPTED,
                    progress=0,
                    result_param2=0,
                    target_system=msg.get_srcSystem(),
                    target_component=msg.get_srcComponent(),
                )
            )

        asyncio.get_running_loop().call_later(self.delay_s, acknowledge)

    def _tick(self, tick: Any, source: int) -> None:
        before = self.ran_step
        super()._tick(tick, source)
        if self.ran_step > before and self.unacknowledged:
            self.ran_unacknowledged.append(self.ran_step)


def test_lockstep_ticks_without_waiting_for_the_assignments_and_still_equals_the_simulator() -> (
    None
):
    # A vehicle decides with the relays' goals, its own included (the simulator's call): the
    # tick after an assignment goes at once, and the acknowledgement is awaited before the
    # next step's relays. This vehicle never applies its DO_REPOSITION and acknowledges it
    # 0.1 s late: the run is the simulator's all the same.
    s = load_scenario("paper", uavs=4, steps=30, overrides=["cs.use_activation=false"])
    late = LateAcknowledging(s, 3, delay_s=0.1)
    flown = run(fly(s, Planner.HL_APF, 3, fleet_uavs=[0, 1, 2], extra=[late]))
    assert flown.summary == simulated(s, Planner.HL_APF, 3)
    assert "reposition" in late.commands
    assert late.ran_unacknowledged  # it flew the step after its assignment before answering
    assert not flown.outcome.dropouts


def _fast_commands() -> Any:
    from protocol.sansio import RetryPolicy

    return RetryPolicy(timeout_s=0.05, backoff=1.0, max_timeout_s=0.05, max_attempts=3)


class Impossible(FakeVehicle):
    """Reports a target the scenario does not have (id 9999) at step `step`."""

    def __init__(self, *args: Any, step: int, far: bool = False, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.bad_step = step
        self.far = far

    def _emit(self, out: list[PrivateMessage | StatusText]) -> None:
        status = out[-1] if out else None
        if not isinstance(status, PlannerStatus) or status.step != self.bad_step:
            super()._emit(out)
            return
        step = status.step
        x_km, y_km = (99.0, 99.0) if self.far else (50.0, 50.0)
        lat, lon = self.geo.km_to_latlon(x_km, y_km)
        forged = TargetDetection(
            mission_id=status.mission_id,
            step=step,
            vehicle_id=self.sysid,
            target_id=self.scenario.targets[0].id if self.far else 9999,
            lat_deg=lat,
            lon_deg=lon,
        )
        counted = dataclasses.replace(status, detection_count=status.detection_count + 1)
        super()._emit([*out[:-1], forged, counted])


@pytest.mark.parametrize(
    ("far", "reason"), [(False, "unknown_target"), (True, "far_detection")], ids=["id", "far"]
)
def test_a_vehicle_reporting_the_impossible_leaves_alone_and_is_counted(
    far: bool, reason: str
) -> None:
    s = load_scenario("paper", uavs=3, steps=12)
    bad = Impossible(s, 0, step=4, far=far)
    flown = run(fly(s, Planner.IAPF, 2, fleet_uavs=[1, 2], extra=[bad]))
    (out,) = flown.outcome.dropouts
    assert (out.uav, out.step, out.reason) == (0, 4, DropReason.REFUSED)
    assert out.detail.startswith(f"report refused ({reason}: ")
    assert flown.outcome.refused_reports == {reason: 1}
    assert json.loads(flown.summary)["failures"] == [{"uav": 0, "step": 4}]


@settings(max_examples=3, deadline=None, suppress_health_check=list(HealthCheck))
@given(seed=st.integers(min_value=0, max_value=2**32))
def test_a_flood_of_hostile_datagrams_with_the_missions_id_changes_nothing(seed: int) -> None:
    s = load_scenario("paper", uavs=4, steps=25, overrides=["cs.use_activation=false"])
    port: list[int] = []
    sent: list[int] = [0]

    def spray(flight: Flight) -> None:
        fuzz = WireFuzzer(
            random.Random(seed), mission_id=flight.plan.mission_id, vehicle_sysids=(1, 2, 3, 4)
        )
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            for _ in range(1500):
                _, data = fuzz.datagram()
                sock.sendto(data, ("127.0.0.1", port[0]))
                sent[0] += 1

    flown = run(
        fly(
            s,
            Planner.HL_APF,
            5,
            observers=[AtStep(3, spray), AtStep(12, spray)],
            on_port=port.append,
        )
    )
    assert flown.summary == simulated(s, Planner.HL_APF, 5)
    assert flown.outcome.dropouts == []
    stats = flown.outcome.station_stats
    assert flown.outcome.link_stats.malformed_datagrams > 0
    assert stats.refused_packets + stats.unregistered_packets > 0
    assert sent[0] == 3000


def test_squadron_statuses_are_their_vehicles_own_reports() -> None:
    """Vehicles that report as squadrons of one (HLAPF_SQUADRON_STATUS from their own
    address) fly the simulator's run; the station refuses none of their entries."""
    s = load_scenario("paper", uavs=4, steps=30, overrides=["cs.use_activation=false"])
    flown = run(fly(s, Planner.HL_APF, 2, squadron_status=True))
    assert flown.summary == simulated(s, Planner.HL_APF, 2)
    assert flown.outcome.station_stats.foreign_entries == 0
    assert all(f.planner.run is not None and f.planner.run.squadron_status for f in flown.fleet)


def test_a_rogue_squadron_status_for_vehicles_at_other_addresses_changes_nothing() -> None:
    """A system registered at its own address (it heartbeats as system id 9) sends, before
    every tick, an HLAPF_SQUADRON_STATUS of the step to come for vehicles 1 to 3, which
    live at other addresses: complete reports, all of them wrong. The station takes no
    entry of it (each counted), so the run is the simulator's."""
    s = load_scenario("paper", uavs=3, steps=20, overrides=["cs.use_activation=false"])
    port: list[int] = []
    rogue = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mav = codec.make_mavlink(9, 1)
    forged: list[int] = []

    def register(p: int) -> None:
        port.append(p)
        rogue.sendto(heartbeat_as(9), ("127.0.0.1", p))

    def forge(step: int, flight: Flight) -> None:
        status = SquadronStatus(
            mission_id=flight.plan.mission_id,
            step=step + 1,
            vehicle_ids=(1, 2, 3),
            cells=((0, 0),) * 3,
            heading_sectors=(0,) * 3,
            alive=(True,) * 3,
            field_magnitudes=(0.0,) * 3,
            assignment_states=(AssignmentState.NONE,) * 3,
            assignment_subareas=(None,) * 3,
            detection_counts=(0,) * 3,
            threat_counts=(0,) * 3,
            move_tiers=(0,) * 3,
        )
        rogue.sendto(heartbeat_as(9) + encoding.encode(status, mav), ("127.0.0.1", port[0]))
        forged.append(step + 1)

    class Forger:
        async def step_done(self, step: int, flight: Flight) -> None:
            if step < s.steps:
                forge(step, flight)

    try:
        flown = run(fly(s, Planner.HL_APF, 6, observers=[Forger()], on_port=register))
    finally:
        rogue.close()
    assert flown.summary == simulated(s, Planner.HL_APF, 6)
    assert flown.outcome.dropouts == []
    assert forged == list(range(1, s.steps + 1))
    assert flown.outcome.station_stats.foreign_entries == 3 * s.steps
    assert refused_counts(flown.outcome)["foreign_squadron_entries"] == 3 * s.steps

"""The ground station against in-process fake vehicles over loopback UDP.

The fakes (`serve_fakes.py`) run the simulator's own pure code behind the lockstep
contract, so every run here must equal `gcs simulate` for the same scenario,
planner and seed, unless a fault makes it differ, and then the difference is
the one the fault explains.
"""

from __future__ import annotations

import asyncio
import json
import socket
import time
from collections.abc import Awaitable, Callable
from typing import Any

import pytest
import serve_fakes
from serve_fakes import FakeVehicle, Faults, Flown, simulated

from gcs.server.config import ServeConfig
from gcs.server.errors import DiscoveryTimeoutError, MissionError, NoVehicleLeftError
from gcs.server.flight import Flight
from gcs.server.roster import DropReason
from gcs.server.serve import serve
from protocol import codec
from protocol.sansio import RetryPolicy
from protocol.states import Planner
from protocol.tlog import read_tlog
from scenarios import load_scenario
from scenarios.failures import failure_schedule

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]

fly = serve_fakes.fly
"""The fakes report no altitude, so they take off by command (a QuadPlane's way)."""


def run(coro: Awaitable[Flown]) -> Flown:
    async def bounded() -> Flown:
        return await asyncio.wait_for(coro, timeout=50)

    return asyncio.run(bounded())


class AtStep:
    """A StepObserver that runs `action` once, after step `step` is recorded."""

    def __init__(self, step: int, action: Callable[[Flight], Any]) -> None:
        self.step = step
        self.action = action

    async def step_done(self, step: int, flight: Flight) -> None:
        if step == self.step:
            result = self.action(flight)
            if asyncio.iscoroutine(result):
                await result


@pytest.mark.parametrize(
    "planner,seed,uavs,steps,overrides",
    [
        # without CS_ACT the cloud server assigns from step 0: DO_REPOSITION every few steps
        (Planner.HL_APF, 3, 10, 60, ["cs.use_activation=false"]),
        (Planner.IAPF, 4, 10, 40, []),
        (Planner.HL_APF, 1, 6, 50, ["cs.use_activation=false"]),
        # the horizon planner: its belief on every vehicle, its matching's goals over the wire
        (Planner.HORIZON, 2, 10, 120, []),
    ],
)
def test_a_lockstep_run_equals_the_simulator(
    planner: Planner, seed: int, uavs: int, steps: int, overrides: list[str]
) -> None:
    s = load_scenario("paper", uavs=uavs, steps=steps, overrides=overrides)
    # no resend within the test's bound: the fakes count every DO_REPOSITION they receive,
    # and a machine that stalled a quarter second (the default first wait) once made a
    # resend the 51st of 50 (resends are protocol/command.py's tests)
    patient = RetryPolicy(timeout_s=30.0, max_timeout_s=30.0, max_attempts=2)
    flown = run(fly(s, planner, seed, command_policy=patient))
    assert flown.summary == simulated(s, planner, seed)
    if planner in (
        Planner.HL_APF,
        Planner.HORIZON,
    ):  # the cloud server's assignments went over the wire
        result = flown.outcome.result
        assert result.assignments and result.releases
        sent = sum(v.commands.count("reposition") for v in flown.fleet)
        assert sent == len([a for a in result.assignments if a.step < steps])  # none after the last
    assert all(v.commands[:3] == ["mode", "arm", "takeoff"] for v in flown.fleet)


def test_scenario_failures_are_commanded_and_equal_the_simulator() -> None:
    s = load_scenario("paper", steps=60, failures=[(3, 30)])
    flown = run(fly(s, Planner.HL_APF, 2))
    assert flown.summary == simulated(s, Planner.HL_APF, 2)
    failed = failure_schedule(s, 2)[30]
    assert sorted(v.uav for v in flown.fleet if v.terminated) == failed
    assert [(d.uav, d.step, d.reason) for d in flown.outcome.dropouts] == [
        (u, 30, DropReason.FAILURE) for u in failed
    ]


def test_killed_vehicles_reproduce_the_failure_experiment() -> None:
    """Vehicles that go silent before step K equal the simulator's failures at K.

    The ground station flies the scenario without failures; the vehicles the
    seed's failure draw would pick stop answering from step 30. Lost after the
    link timeout, they are out from step 30 at their cells of step 29, which
    is what `gcs simulate --fail 2@30` does: the summaries agree in everything
    but the scenario hash (the failures are part of the scenario).
    """
    seed = 5
    with_failures = load_scenario("paper", steps=50, failures=[(2, 30)])
    doomed = failure_schedule(with_failures, seed)[30]
    s = load_scenario("paper", steps=50)
    faults = {u: Faults(silent_from_step=30) for u in doomed}
    flown = run(fly(s, Planner.HL_APF, seed, faults=faults, link_timeout_s=1.0))
    got = json.loads(flown.summary)
    want = json.loads(simulated(with_failures, Planner.HL_APF, seed))
    got.pop("scenario_hash"), want.pop("scenario_hash")
    assert got == want
    assert got["failures"] == [{"uav": u, "step": 30} for u in doomed]
    assert {(d.uav, d.reason) for d in flown.outcome.dropouts} == {
        (u, DropReason.LOST) for u in doomed
    }


def test_lost_reports_and_duplicates_change_nothing() -> None:
    s = load_scenario("paper", steps=40)
    faults = {
        0: Faults(drop_first_report={0, 7, 8, 20}),
        3: Faults(duplicate_reports=True),
        9: Faults(drop_first_report={39}),
    }
    flown = run(fly(s, Planner.HL_APF, 8, faults=faults, tick_resend_s=0.05))
    assert flown.summary == simulated(s, Planner.HL_APF, 8)
    assert flown.outcome.resends >= 5  # each lost report was asked for again


def test_a_slow_step_is_waited_for_not_resent_to() -> None:
    # UAV 2 takes 0.3 s a step: once a step has measured that, no resend goes out
    # before twice the step time, so a slow swarm is not flooded with copies
    s = load_scenario("paper", steps=12)
    faults = {2: Faults(step_delay_s=0.3)}
    flown = run(fly(s, Planner.IAPF, 4, faults=faults, tick_resend_s=0.05))
    assert flown.summary == simulated(s, Planner.IAPF, 4)
    # without pacing 0.05, 0.1, 0.2 would resend three times in each of the 13 steps
    assert flown.outcome.resends <= 3


def test_a_late_vehicle_is_waited_for() -> None:
    s = load_scenario("paper", steps=30)
    flown = run(fly(s, Planner.IAPF, 6, faults={4: Faults(start_delay_s=1.5)}))
    assert flown.summary == simulated(s, Planner.IAPF, 6)
    assert flown.outcome.setup_s >= 1.4


def test_a_link_lost_before_the_announcement_is_not_a_dropout() -> None:
    s = load_scenario("paper", steps=30)
    faults = {0: Faults(flap_s=1.6), 9: Faults(start_delay_s=2.4)}
    flown = run(fly(s, Planner.HL_APF, 6, faults=faults, link_timeout_s=0.8))
    assert flown.summary == simulated(s, Planner.HL_APF, 6)
    assert flown.outcome.dropouts == []


def test_a_vehicle_that_comes_back_is_readmitted_as_the_simulators_outage(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Silent past the link timeout, then back: in again at the next step, and the run is
    `gcs simulate` with that UAV's outage (but for the scenario hash)."""
    s = load_scenario("paper", steps=60)
    faults = {2: Faults(silent_from_step=20, resume_after_s=1.5)}
    # hold the mission at step 25 until the vehicle has spoken again
    pause = AtStep(25, lambda flight: asyncio.sleep(2.2))
    with caplog.at_level("WARNING", logger="gcs.server"):
        flown = run(fly(s, Planner.HL_APF, 4, faults=faults, link_timeout_s=1.0, observers=[pause]))
    summary = json.loads(flown.summary)
    assert summary["failures"] == [{"uav": 2, "step": 20}]
    assert summary["rejoins"] == [{"uav": 2, "step": 26}]
    assert summary["curves"]["alive"][19:27] == [10, 9, 9, 9, 9, 9, 9, 10]
    (out,) = flown.outcome.dropouts
    assert (out.uav, out.step, out.back, out.reason) == (2, 20, 26, DropReason.LOST)
    assert "system id 3 is back: re-admitted at the next step" in caplog.text
    want = json.loads(
        simulated(load_scenario("paper", steps=60, outages=[(2, 20, 26)]), Planner.HL_APF, 4)
    )
    summary.pop("scenario_hash"), want.pop("scenario_hash")
    assert summary == want


def test_with_rejoins_off_a_vehicle_that_comes_back_stays_out(
    caplog: pytest.LogCaptureFixture,
) -> None:
    s = load_scenario("paper", steps=60)
    faults = {2: Faults(silent_from_step=20, resume_after_s=1.5)}
    pause = AtStep(25, lambda flight: asyncio.sleep(2.2))
    with caplog.at_level("WARNING", logger="gcs.server"):
        flown = run(
            fly(
                s,
                Planner.HL_APF,
                4,
                faults=faults,
                link_timeout_s=1.0,
                observers=[pause],
                rejoin=False,
            )
        )
    summary = json.loads(flown.summary)
    assert summary["failures"] == [{"uav": 2, "step": 20}] and "rejoins" not in summary
    assert summary["curves"]["alive"][-1] == 9  # it never came back in
    assert not flown.fleet[2].silent  # although it did speak again
    assert "system id 3 is back" in caplog.text and "rejoins are off" in caplog.text


def test_the_scenarios_outages_are_flown_as_the_simulator_flies_them() -> None:
    """`outages:` in the scenario: out at its step, re-admitted at its back step, exactly
    `gcs simulate` (the hash included); one UAV twice, one whose failure falls inside."""
    s = load_scenario(
        "paper",
        steps=60,
        overrides=["cs.use_activation=false"],
        outages=[(2, 10, 18), (2, 30, 31), (5, 40, 55)],
    )
    flown = run(fly(s, Planner.HL_APF, 3))
    assert flown.summary == simulated(s, Planner.HL_APF, 3)
    summary = json.loads(flown.summary)
    assert summary["rejoins"] == [
        {"uav": 2, "step": 18},
        {"uav": 2, "step": 31},
        {"uav": 5, "step": 55},
    ]


def test_a_uav_that_fails_while_out_stays_out() -> None:
    seed = 0
    s = load_scenario("paper", steps=50, failures=[(3, 30)], outages=[(6, 20, 40), (1, 25, 35)])
    assert failure_schedule(s, seed)[30] == [0, 2, 6]  # UAV 6 fails while it is out
    flown = run(fly(s, Planner.IAPF, seed))
    assert flown.summary == simulated(s, Planner.IAPF, seed)
    summary = json.loads(flown.summary)
    assert summary["rejoins"] == [{"uav": 1, "step": 35}]  # UAV 1 only
    assert summary["curves"]["alive"][-1] == 7


def test_a_vehicle_reporting_itself_dead_is_out_from_that_step() -> None:
    s = load_scenario("paper", steps=30)
    flown = run(fly(s, Planner.IAPF, 2, faults={6: Faults(dead_from_step=15)}))
    summary = json.loads(flown.summary)
    assert summary["failures"] == [{"uav": 6, "step": 15}]
    assert [(d.uav, d.step, d.reason) for d in flown.outcome.dropouts] == [
        (6, 15, DropReason.FAILURE)
    ]
    assert flown.fleet[6].ran_step == 15  # never ticked again


def test_a_duplicate_system_id_is_refused_and_the_mission_unharmed() -> None:
    s = load_scenario("paper", steps=30)
    twin = FakeVehicle(s, 3, faults=Faults(start_delay_s=0.1))
    # the original registered at discovery; hold step 0 until the twin has spoken
    hold = AtStep(0, lambda flight: asyncio.sleep(0.6))
    flown = run(fly(s, Planner.HL_APF, 2, extra=[twin], observers=[hold]))
    assert flown.summary == simulated(s, Planner.HL_APF, 2)
    assert flown.outcome.station_stats.refused_packets > 0
    assert twin.ran_step == -1  # it was never ticked


def test_malformed_datagrams_are_counted_and_ignored() -> None:
    s = load_scenario("paper", steps=30)
    m = codec.mavlink_module()
    good = codec.pack(codec.make_mavlink(1, 1), m.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3))
    junk = [
        b"",
        b"\x00" * 40,
        bytes(range(256)),
        good[:-3],  # truncated
        good[:-1] + bytes([good[-1] ^ 0xFF]),  # bad CRC
        b"\xfd\xff" + b"\x01" * 20,  # a header that promises more than it has
    ]

    port: list[int] = []

    def spray(flight: Flight) -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            for data in junk * 5:
                sock.sendto(data, ("127.0.0.1", port[0]))

    result = run(fly(s, Planner.IAPF, 3, observers=[AtStep(10, spray)], on_port=port.append))
    assert result.summary == simulated(s, Planner.IAPF, 3)
    # the empty datagram may never reach the socket layer as a datagram on some kernels
    assert result.outcome.link_stats.malformed_datagrams >= 5 * (len(junk) - 1)


def test_a_vehicle_with_another_scenario_leaves_the_mission_and_the_rest_fly() -> None:
    s = load_scenario("paper", steps=20)
    flown = run(fly(s, Planner.HL_APF, 0, faults={4: Faults(wrong_scenario=True)}))
    (out,) = flown.outcome.dropouts
    assert (out.uav, out.sysid, out.step, out.reason) == (4, 5, 0, DropReason.REFUSED)
    assert "scenario mismatch" in out.detail
    summary = json.loads(flown.summary)
    assert summary["failures"] == [{"uav": 4, "step": 0}]
    assert set(summary["curves"]["alive"]) == {9}


def test_when_every_vehicle_refuses_the_scenario_the_mission_is_aborted() -> None:
    s = load_scenario("paper", uavs=2, steps=5)
    faults = {u: Faults(wrong_scenario=True) for u in range(2)}
    with pytest.raises(NoVehicleLeftError, match=r"system id 1: refused .*scenario mismatch"):
        run(fly(s, Planner.IAPF, 0, faults=faults))


def test_missing_vehicles_are_named_when_discovery_times_out() -> None:
    s = load_scenario("paper", steps=20)
    with pytest.raises(DiscoveryTimeoutError, match=r"system id\(s\) 3, 7"):
        run(fly(s, Planner.HL_APF, 0, fleet_uavs=[0, 1, 3, 4, 5, 7, 8, 9], discovery_timeout_s=0.8))


def test_fewer_vehicles_than_uavs_fly_when_expected_so(caplog: pytest.LogCaptureFixture) -> None:
    s = load_scenario("paper", steps=20)
    straggler = FakeVehicle(s, 9, faults=Faults(start_delay_s=1.0))
    pause = AtStep(10, lambda flight: asyncio.sleep(1.5))  # let it arrive mid-mission
    with caplog.at_level("WARNING", logger="gcs.server"):
        flown = run(
            fly(
                s,
                Planner.IAPF,
                0,
                fleet_uavs=list(range(8)),
                extra=[straggler],
                expect=8,
                observers=[pause],
            )
        )
    summary = json.loads(flown.summary)
    assert summary["failures"] == [{"uav": 8, "step": 0}, {"uav": 9, "step": 0}]
    assert set(summary["curves"]["alive"]) == {8}
    assert "system id 10 arrived after the mission started" in caplog.text
    assert straggler.ran_step == -1


def test_a_vehicle_refusing_set_up_commands_leaves_the_mission_naming_the_command() -> None:
    s = load_scenario("paper", steps=20)
    flown = run(fly(s, Planner.HL_APF, 0, faults={1: Faults(refuse_commands=True)}))
    (out,) = flown.outcome.dropouts
    assert (out.uav, out.step, out.reason) == (1, 0, DropReason.REFUSED)
    assert out.detail.startswith("answered MAV_CMD_DO_SET_MODE with DENIED")
    assert json.loads(flown.summary)["failures"] == [{"uav": 1, "step": 0}]


def test_the_tlog_holds_every_packet_in_and_out(tmp_path: Any) -> None:
    s = load_scenario("paper", steps=10)
    tlog = tmp_path / "m.tlog"
    flown = run(fly(s, Planner.IAPF, 0, tlog_path=tlog))
    records = list(read_tlog(tlog))
    stats = flown.outcome.link_stats
    parser = codec.make_mavlink(0, 0, robust=True)
    kinds = [parser.parse_buffer(r.packet)[0].get_type() for r in records]
    assert "HLAPF_TICK" in kinds and "HLAPF_PLANNER_STATUS" in kinds and "HEARTBEAT" in kinds
    assert kinds.count("HLAPF_PLANNER_STATUS") >= 10 * 11
    assert len(records) >= stats.messages_in
    stamps = [r.timestamp_us for r in records]
    assert stamps == sorted(stamps)


def test_real_time_mode_keeps_the_clock_and_completes() -> None:
    s = load_scenario("paper", steps=12)
    flown = run(
        fly(
            s,
            Planner.HL_APF,
            0,
            realtime=True,
            step_s=1.0,
            speedup=5.0,
            faults={1: Faults(drop_first_report={5})},
        )
    )
    out = flown.outcome
    assert 2.4 <= out.mission_s < 6.0  # 13 periods of 0.2 s, give or take the machine
    # its dropped report is made good by the resend of the tick within the period
    assert out.late_reports.get(1, 0) == 0
    assert json.loads(flown.summary)["curves"]["alive"] == [10] * 13


def test_a_failing_watcher_aborts_the_mission_at_once() -> None:
    """As `--spawn` does when `vehicles spawn` exits with an error."""
    s = load_scenario("paper", uavs=2, steps=10)

    async def spawner_died() -> None:
        await asyncio.sleep(0.2)
        raise MissionError("vehicles spawn exited with code 2")

    async def go() -> None:
        config = ServeConfig(listen="udpin:127.0.0.1:0", discovery_timeout_s=30.0)
        await serve(s, Planner.IAPF, 0, config, watchers=[spawner_died])

    t0 = time.monotonic()
    with pytest.raises(MissionError, match="exited with code 2"):
        asyncio.run(asyncio.wait_for(go(), timeout=20))
    assert time.monotonic() - t0 < 5  # not the discovery timeout

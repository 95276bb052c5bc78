"""MqttObserver on gcs serve's own `Flight`: steps published, commands applied at the boundary."""

from __future__ import annotations

import asyncio
import json
from typing import Any

import numpy as np
import pytest

from gcs.mission import StepReport, StepReports
from gcs.mqtt import MissionInfo, MqttBridge, MqttSettings
from gcs.mqtt.observer import MqttObserver, OperatorAbortError
from gcs.server.flight import Flight, MissionPlan
from gcs.server.roster import DropReason
from protocol.states import AssignmentState, Planner
from scenarios import Scenario, load_scenario
from scenarios.schema import start_cells

pytestmark = [pytest.mark.mqtt, pytest.mark.integration]

FAST = {"reconnect_min_s": 0.05, "reconnect_max_s": 0.2, "flush_timeout_s": 3.0}


def flown_report(s: Scenario, u: int, k: int) -> StepReport:
    """UAV u flying north one cell per step (what a vehicle would report)."""
    x, y = start_cells(s)[u]
    return StepReport(
        uav=u,
        cell=(x, y + k),
        heading=2,
        alive=True,
        field_magnitude=0.5,
        assignment_state=AssignmentState.NONE,
        move_tier=0 if k else -1,
    )


async def fly(
    flight: Flight, observer: MqttObserver, done: list[int], lose: tuple[int, int]
) -> None:
    """What gcs.server.loop does around its observers, without the network."""
    s = flight.plan.scenario
    for k in range(s.steps + 1):
        if k == lose[1]:
            flight.drop(lose[0], k, DropReason.LOST)
        reports = []
        for u in range(s.uavs.count):
            out = flight.roster.dropout(u)
            gone = out is not None and out.step <= k
            reports.append(flight.out_report(u) if gone else flown_report(s, u, k))
        flight.log.record_step(k, StepReports.of(reports))
        flight.next_step = k + 1
        for r in reports:
            flight.last[r.uav] = r
        done.append(k)  # recorded
        await observer.step_done(k, flight)
        await asyncio.sleep(0.01)


def setup(broker: Any, steps: int, prefix: str) -> tuple[Flight, MissionInfo, MqttSettings]:
    scenario = load_scenario("paper", uavs=3, steps=steps)
    plan = MissionPlan.make(scenario, Planner.HL_APF, 0, mission_id=31)
    info = MissionInfo(mission_id=31, scenario=scenario, planner=Planner.HL_APF, seed=0)
    settings = MqttSettings.from_url(
        broker.url, prefix=prefix, control=True, username="gcs", **FAST
    )
    return Flight(plan), info, settings


def test_a_served_mission_pauses_disables_and_aborts(broker: Any, recorder: Any, arun: Any) -> None:
    async def body() -> Any:
        flight, info, settings = setup(broker, 400, "t/obs")
        async with recorder(broker.port, "t/obs/#") as rec, MqttBridge(settings, info) as bridge:
            assert await bridge.wait_connected(5)
            observer = MqttObserver(bridge)
            done: list[int] = []
            mission = asyncio.create_task(fly(flight, observer, done, lose=(2, 3)))

            async def send(name: str, **fields: Any) -> Any:
                key = f"{name}-{len(rec.messages)}"
                await rec.client.publish(f"t/obs/cmd/{name}", json.dumps({"id": key, **fields}))
                m = await rec.wait_for(
                    lambda m: m.topic == f"t/obs/cmd/{name}/reply" and m.json()["id"] == key
                )
                return m.json()

            await rec.wait_for(lambda m: m.topic == "t/obs/metrics" and m.json()["step"] >= 5)
            paused = await send("pause")
            at = paused["applied_at_step"]
            await asyncio.sleep(0.3)
            held = done[-1]
            disabled = await send("disable_vehicle", sysid=2, reason="test")
            lost = await send("disable_vehicle", sysid=3)
            prior = await send("add_target_prior", target_id=3, lat_deg=-35.3, lon_deg=149.2)
            await asyncio.sleep(0.1)
            still_held = done[-1]
            resumed = await send("resume")
            await rec.wait_for(lambda m: m.topic == "t/obs/metrics" and m.json()["step"] >= at + 5)
            aborted = await send("abort", reason="enough")
            with pytest.raises(OperatorAbortError, match="aborted by an operator at step"):
                await asyncio.wait_for(mission, 5)
            return paused, held, still_held, disabled, lost, prior, resumed, aborted, rec, flight

    paused, held, still_held, disabled, lost, prior, resumed, aborted, rec, flight = arun(
        body(), 30
    )
    at = paused["applied_at_step"]
    assert held == still_held == at, "while paused no step may be recorded"
    assert disabled["result"] == "ok" and disabled["applied_at_step"] == at
    out = flight.roster.dropout(1)
    assert out is not None and out.step == at + 1 and out.reason is DropReason.FAILURE
    assert (
        lost["result"] == "error" and lost["reason"] == "vehicle 3 is already out: lost at step 3"
    )
    assert prior["result"] == "error" and "only before step 0" in prior["reason"]
    assert resumed["result"] == "ok" and aborted["result"] == "ok"
    links = {m.topic: m.json() for m in rec.messages if m.topic.endswith("/link")}
    assert links["t/obs/vehicles/1/link"]["status"] == "up"
    assert links["t/obs/vehicles/2/link"]["status"] == "disabled"
    assert links["t/obs/vehicles/2/link"]["step"] == at + 1
    assert links["t/obs/vehicles/3/link"] == {
        **links["t/obs/vehicles/3/link"],
        "status": "lost",
        "step": 3,
    }
    alive = {m["step"]: m["alive_count"] for m in rec.on("t/obs/metrics")}
    assert alive[2] == 3 and alive[3] == 2 and alive[at] == 2 and alive[at + 1] == 1
    statuses = [m["status"] for m in rec.on("t/obs/status")]
    assert statuses[-3:] == ["paused", "running", "aborted"]


def test_a_served_mission_ends_with_its_summary(broker: Any, recorder: Any, arun: Any) -> None:
    async def body() -> Any:
        flight, info, settings = setup(broker, 4, "t/end")
        async with recorder(broker.port, "t/end/#") as rec:
            async with MqttBridge(settings, info) as bridge:
                observer = MqttObserver(bridge)
                await fly(flight, observer, [], lose=(0, 99))
                result = flight.log.result(np.zeros((5, len(info.scenario.targets), 2)), 0.0)
                observer.finish(result)
            await rec.wait_for(lambda m: m.topic == "t/end/status" and b"finished" in m.payload)
            return rec, result

    rec, result = arun(body(), 20)
    assert [m["step"] for m in rec.on("t/end/metrics")] == [0, 1, 2, 3, 4]
    (summary,) = rec.on("t/end/summary")
    assert summary["summary"] == json.loads(json.dumps(result.summary()))
    assert rec.on("t/end/status")[-1]["step"] == 4

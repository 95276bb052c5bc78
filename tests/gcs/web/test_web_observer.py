"""WebObserver on a mission served to in-process fake vehicles (real UDP, real MAVLink).

The page's record of a served run is the simulator's, step for step; the
vehicle list reads the station's fleet; pause and disable_vehicle from the
page act at step boundaries as the MQTT bridge's do.
"""

from __future__ import annotations

import asyncio
import json

import pytest
from serve_fakes import fly
from webhelp import empty_history

from gcs.mqtt.commands import DisableVehicle, Pause, Resume
from gcs.mqtt.info import MissionInfo
from gcs.server.roster import DropReason
from gcs.sim import simulate
from gcs.web.control import WebControl
from gcs.web.observer import WebObserver
from gcs.web.replay import DISABLED_DETAIL, Recorder
from protocol.states import Planner
from scenarios import load_scenario

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]


def test_the_page_of_a_served_run_is_the_simulated_one() -> None:
    scenario = load_scenario("paper", uavs=3, steps=25, overrides=["cs.use_activation=false"])
    recorder = Recorder()
    simulate(scenario, Planner.HL_APF, 4, on_step=recorder.on_step)
    history = empty_history(recorder)
    observer = WebObserver(history)
    rows_seen: list[list[dict[str, object]]] = []

    class Peek:
        async def step_done(self, step: int, flight: object) -> None:
            if step == 10:
                await asyncio.sleep(0.5)  # a heartbeat since the arming (they come every 0.2 s)
                assert history.fleet is not None
                rows_seen.append(history.fleet())

    asyncio.run(
        fly(scenario, Planner.HL_APF, 4, observers=[observer, Peek()], on_station=observer.attach)
    )
    assert history.steps == 26
    for k in range(26):
        assert json.loads(history.records[k]) == json.loads(json.dumps(recorder.views[k].record))
        assert history.views[k].layer == recorder.views[k].layer
    assert history.status == "running"
    (rows,) = rows_seen
    assert [r["sysid"] for r in rows] == [1, 2, 3]
    for r in rows:
        assert r["link"] == "connected" and r["armed"] is True and r["mode"] == "GUIDED"
        assert r["out"] is None and r["failsafe"] is False
        assert isinstance(r["last_heard_s_ago"], float) and r["last_heard_s_ago"] < 5


def test_pause_disable_and_resume_from_the_page() -> None:
    scenario = load_scenario("paper", uavs=3, steps=12)
    info = MissionInfo(mission_id=77, scenario=scenario, planner=Planner.HL_APF, seed=1)
    recorder = Recorder()
    simulate(scenario, Planner.HL_APF, 1, on_step=recorder.on_step)
    history = empty_history(recorder, control=True)
    control = WebControl(info)
    observer = WebObserver(history, control)

    async def operator() -> list[object]:
        said = [await control.submit(Pause())]  # sent before step 0: applied after it
        assert control.mission.paused and history.status == "paused"
        await asyncio.sleep(0.5)
        assert history.steps == 1  # held at the boundary
        said.append(await control.submit(DisableVehicle(sysid=2, uav=1)))
        said.append(await control.submit(DisableVehicle(sysid=2, uav=1)))
        said.append(await control.submit(Resume()))
        return said

    async def body() -> tuple[object, list[object]]:
        task = asyncio.create_task(operator())
        flown = await fly(
            scenario, Planner.HL_APF, 1, observers=[observer], on_station=observer.attach
        )
        return flown, await task

    flown, said = asyncio.run(body())
    pause, disable, again, resume = said
    assert pause.applied_at_step == 0 and disable.applied_at_step == 0  # type: ignore[attr-defined]
    assert again.error == "vehicle 2 is already disabled"  # type: ignore[attr-defined]
    assert resume.applied_at_step == 0  # type: ignore[attr-defined]
    (out,) = flown.outcome.dropouts  # type: ignore[attr-defined]
    assert (out.uav, out.step, out.reason, out.detail) == (
        1,
        1,
        DropReason.FAILURE,
        DISABLED_DETAIL,
    )
    assert flown.outcome.result.failures == [(1, 1)]  # type: ignore[attr-defined]
    states = [json.loads(r)["uavs"][1]["state"] for r in history.records]
    assert states == ["iapf"] + ["disabled"] * 12
    assert history.status == "running"
    control.end()
    assert asyncio.run(_late(control)).error == "the mission has ended"


async def _late(control: WebControl) -> object:
    return await control.submit(Pause())

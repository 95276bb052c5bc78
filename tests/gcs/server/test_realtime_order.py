"""Real time keeps lockstep's order: assignments are acknowledged before the next tick.

With vehicles that keep up (the in-process fakes answer in milliseconds), a
real-time run is the lockstep run, hence `gcs simulate`'s, assignments
included (issue 20: they used to apply one step late).
"""

from __future__ import annotations

import asyncio
import functools
import json

import pytest
import serve_fakes
from serve_fakes import Flown, simulated

from gcs.server.config import Takeoff
from protocol.states import Planner
from scenarios import load_scenario

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]

fly = functools.partial(serve_fakes.fly, takeoff=Takeoff.COMMAND)
"""The fakes report no altitude, so they take off by command (a QuadPlane's way)."""


def run(coro: object) -> Flown:
    async def bounded() -> Flown:
        return await asyncio.wait_for(coro, timeout=50)  # type: ignore[arg-type]

    return asyncio.run(bounded())


def test_a_real_time_run_with_assignments_equals_the_simulator() -> None:
    s = load_scenario("paper", uavs=4, steps=25, overrides=["cs.activation_remaining_targets=20"])
    want = simulated(s, Planner.HL_APF, 3)
    assert json.loads(want)["assignments"], "the scenario must make the cloud server assign"
    # periods of 0.5 s: the fakes keep up even on a loaded machine
    flown = run(fly(s, Planner.HL_APF, 3, realtime=True, step_s=1.0, speedup=2.0))
    assert flown.outcome.late_reports == {}
    assert flown.summary == want

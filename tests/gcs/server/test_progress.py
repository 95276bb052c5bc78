"""The live status line: what it says, how often it redraws, logs above it."""

from __future__ import annotations

import asyncio
import io
import logging

import pytest

from gcs.mission import StepReport, StepReports
from gcs.server.flight import Flight, MissionPlan
from gcs.server.progress import LoggedProgress, StatusLine
from protocol.states import AssignmentState, Planner
from scenarios import load_scenario


def flight_after_step_0() -> Flight:
    s = load_scenario("paper", uavs=3, steps=5)
    f = Flight(MissionPlan.make(s, Planner.HL_APF, 0, mission_id=1))
    f.log.record_step(
        0,
        StepReports.of(
            [
                StepReport(
                    uav=u,
                    cell=(10 * u, 0),
                    heading=2,
                    alive=u != 1,
                    field_magnitude=0.0,
                    assignment_state=AssignmentState.NONE,
                    move_tier=-1,
                )
                for u in range(3)
            ]
        ),
    )
    return f


def test_the_line_says_step_vehicles_targets_coverage_assignments() -> None:
    text = StatusLine.text(0, flight_after_step_0())
    assert text.startswith("step 0/5  vehicles 2/3  targets 0/20  coverage ")
    assert text.endswith("assignments 0")


def test_redraws_are_rate_limited_but_the_last_step_always_shows() -> None:
    stream = io.StringIO()
    line = StatusLine(stream, min_interval_s=60.0)
    f = flight_after_step_0()

    async def steps() -> None:
        for k in (0, 1, 2, 5):
            await line.step_done(k, f)

    asyncio.run(steps())
    frames = stream.getvalue().split("\r\x1b[K")[1:]
    assert [fr.split()[1] for fr in frames] == ["0/5", "5/5"]


def test_log_records_are_printed_above_the_line() -> None:
    stream = io.StringIO()
    line = StatusLine(stream)
    asyncio.run(line.step_done(0, flight_after_step_0()))
    logger = logging.getLogger("test.progress")
    logger.addHandler(line.handler(logging.Formatter("gcs serve: %(message)s")))
    logger.warning("system id %d: link lost", 3)
    assert stream.getvalue().endswith("\r\x1b[Kgcs serve: system id 3: link lost\n")
    line.clear()
    assert stream.getvalue().endswith("link lost\n")  # nothing left to erase


def test_without_a_terminal_progress_is_logged_every_period_and_at_the_end(
    caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    now = [100.0]
    monkeypatch.setattr("gcs.server.progress.time.monotonic", lambda: now[0])
    progress = LoggedProgress(period_s=10.0)
    f = flight_after_step_0()

    async def steps() -> None:
        for k, at_s in ((0, 100.0), (1, 105.0), (2, 110.5), (3, 115.0), (5, 116.0)):
            now[0] = at_s
            await progress.step_done(k, f)

    with caplog.at_level(logging.INFO, logger="gcs.server"):
        asyncio.run(steps())
    assert [r.getMessage().split()[1] for r in caplog.records] == ["2/5", "5/5"]

"""gcs.web.history: steps in order, each encoded once, pages woken, the end kept."""

from __future__ import annotations

import asyncio
import json

import pytest
from webhelp import empty_history

from gcs.result import RunResult
from gcs.web.replay import Recorder


def test_updates_hold_every_step_since_the_last(recorded: tuple[Recorder, RunResult]) -> None:
    recorder, _ = recorded
    h = empty_history(recorder)
    assert json.loads(h.update_message(0))["steps"] == []
    for view in recorder.views[:5]:
        h.append(view)
    update = json.loads(h.update_message(2))
    assert update["first"] == 2
    assert [r["step"] for r in update["steps"]] == [2, 3, 4]
    assert update["heavy"]["step"] == 4  # the newest step's heavy part only
    assert update["state"] == {"status": "waiting", "reason": None}
    assert update["fleet"] is None and update["summary"] is None
    nothing_new = json.loads(h.update_message(5))
    assert nothing_new["steps"] == [] and nothing_new["heavy"] is None


def test_steps_come_in_order(recorded: tuple[Recorder, RunResult]) -> None:
    recorder, _ = recorded
    h = empty_history(recorder)
    h.append(recorder.views[0])
    with pytest.raises(ValueError, match="step 2 after 1 steps"):
        h.append(recorder.views[2])
    with pytest.raises(ValueError, match="status"):
        h.set_status("flying")


def test_the_heavy_part_is_encoded_once(recorded: tuple[Recorder, RunResult]) -> None:
    recorder, _ = recorded
    h = empty_history(recorder)
    for view in recorder.views[:3]:
        h.append(view)
    assert h.heavy(1) is h.heavy(1)
    with pytest.raises(IndexError):
        h.heavy(3)


def test_pages_are_woken_by_every_change(recorded: tuple[Recorder, RunResult]) -> None:
    recorder, _ = recorded

    async def body() -> None:
        h = empty_history(recorder)
        event = h.subscribe()
        assert event.is_set()  # a new page sends at once
        event.clear()
        h.append(recorder.views[0])
        assert event.is_set()
        event.clear()
        version = h.version
        h.touch()
        assert event.is_set() and h.version == version + 1
        h.unsubscribe(event)
        event.clear()
        h.set_status("running")
        assert not event.is_set()

    asyncio.run(body())


def test_the_end_keeps_the_summary_and_the_last_vehicle_list(
    recorded: tuple[Recorder, RunResult],
) -> None:
    recorder, result = recorded
    h = empty_history(recorder)
    reads = []

    def fleet() -> list[dict[str, object]]:
        reads.append(1)
        return [{"uav": 0, "link": "connected", "n": len(reads)}]

    h.fleet = fleet
    h.append(recorder.views[0])
    h.finish(result.summary())
    update = json.loads(h.update_message(0))
    assert update["state"]["status"] == "finished"
    assert update["summary"]["targets_found"] == result.summary()["targets_found"]
    frozen = update["fleet"]
    assert json.loads(h.update_message(0))["fleet"] == frozen  # read at the end, then kept

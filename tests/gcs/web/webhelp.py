"""Helpers for the live map's tests (plain test code; conftest.py puts this folder on the path)."""

from __future__ import annotations

from gcs.web.frames import mission_record, partition_record
from gcs.web.history import MissionHistory
from gcs.web.replay import Recorder


def empty_history(recorder: Recorder, *, control: bool = False) -> MissionHistory:
    """A live history of `recorder`'s mission with no step yet (the test appends them)."""
    log = recorder.log
    assert log is not None
    return MissionHistory(
        mission_record(log.scenario, log.planner, log.seed, kind="live", control=control),
        partition=partition_record(log.scenario, log.planner),
    )

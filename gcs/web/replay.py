"""A finished mission for the page: rebuilt from a run folder, or recorded by the simulator.

`gcs replay RUN_DIR --web` rebuilds every step from the run's tlogs (every
network's) through `gcs.check.rebuild_run` (the code `gcs check` audits a run
with), so the page shows the steps as the ground station recorded them, not as its summary says.
`gcs simulate --web` records the in-process run through the simulator's step
hook. Either way the page gets the whole mission at once and plays it with
its time slider.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from gcs.check import read_records, rebuild_run
from gcs.mission import MissionLog, StepReports
from gcs.result import RunResult
from gcs.web.frames import Json, StepView, mission_record, partition_record, step_view
from gcs.web.history import MissionHistory

DISABLED_DETAIL = "disabled from the web page"
"""The dropout detail `gcs serve --web-control` records for an operator's disable."""

_OUT_OF_REASON = {"failure": "failed", "lost": "lost", "refused": "refused"}


class Recorder:
    """Collects a `StepView` per step from a driver's step hook (`on_step(step, log, reports)`)."""

    def __init__(self, dropouts: Mapping[int, tuple[int, str]] | None = None) -> None:
        """`dropouts`: UAV -> (first step out, map state), as a served run recorded them."""
        self.dropouts = dict(dropouts or {})
        self.views: list[StepView] = []
        self.log: MissionLog | None = None

    def on_step(self, step: int, log: MissionLog, reports: StepReports) -> None:
        """Record `step` (right after `log.record_step`)."""
        out = {u: state for u, (k, state) in self.dropouts.items() if k <= step}
        self.views.append(step_view(step, log, reports, out=out))
        self.log = log

    def history(
        self,
        *,
        kind: str,
        summary: Json,
        keys: Sequence[int] | None = None,
        mission_id: int | None = None,
    ) -> MissionHistory:
        """The recorded mission, finished, for the page."""
        log = self.log
        if log is None:
            raise ValueError("Recorder.history: no step was recorded")
        history = MissionHistory(
            mission_record(
                log.scenario,
                log.planner,
                log.seed,
                kind=kind,
                keys=keys,
                mission_id=mission_id,
            ),
            partition=partition_record(log.scenario, log.planner),
            status="replay",
        )
        for view in self.views:
            history.append(view)
        history.finish(summary, status="replay")
        return history


def run_dropouts(serve: Json) -> dict[int, tuple[int, str]]:
    """UAV -> (step, map state) of each dropout in a run's serve.json."""
    out: dict[int, tuple[int, str]] = {}
    dropouts = serve.get("dropouts", [])
    assert isinstance(dropouts, list)
    for d in dropouts:
        state = (
            "disabled"
            if d.get("detail") == DISABLED_DETAIL
            else _OUT_OF_REASON.get(str(d["reason"]), "failed")
        )
        out[int(d["uav"])] = (int(d["step"]), state)
    return out


def history_from_run(run_dir: str | Path) -> MissionHistory:
    """Every step of a served run, rebuilt from its tlogs (raises gcs.check.CheckError)."""
    records = read_records(run_dir)
    recorder = Recorder(run_dropouts(records.serve))
    rebuilt = rebuild_run(records, recorder.on_step)
    return recorder.history(
        kind="replay",
        summary=records.summary,
        keys=rebuilt.keys,
        mission_id=records.mission_id,
    )


def history_from_simulation(recorder: Recorder, result: RunResult) -> MissionHistory:
    """The in-process run `recorder` saw (`gcs simulate --web`)."""
    return recorder.history(kind="simulate", summary=result.summary())

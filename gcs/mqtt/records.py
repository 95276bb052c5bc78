"""One step of a mission as the bridge publishes it, from either driver's record.

`gcs serve` has a `MissionLog` and the step's `StepReport`s; `gcs simulate`
has a finished `RunResult`. Both become the same `MissionStep`, so the bridge
has one publishing path and a subscriber cannot tell which driver flew the
mission (except that a replay lacks the onboard-only fields, sent as null).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, TypeVar

from gcs.cs import Assignment
from gcs.metrics import Curves
from gcs.mission import MissionLog, StepReport
from gcs.result import Detection, RunResult
from protocol.states import AssignmentState


@dataclass(frozen=True, kw_only=True)
class VehicleSample:
    """One UAV at the end of a step."""

    uav: int
    """UAV index (system id minus the first system id)."""
    cell: tuple[int, int]
    """Grid cell after the step's move."""
    alive: bool
    """False once failed, lost or disabled."""
    heading: int | None = None
    """Heading sector 0..7 counter-clockwise from east (None: not recorded)."""
    field_magnitude: float | None = None
    """|F_i| of the step's decision (None: not recorded)."""
    assignment_state: AssignmentState | None = None
    """CS_flag after the release check (None: not recorded)."""
    move_tier: int | None = None
    """Constraint tier of the move, -1 for no move (None: not recorded)."""

    @classmethod
    def from_report(cls, report: StepReport) -> VehicleSample:
        """Everything a vehicle reported for the step."""
        return cls(
            uav=report.uav,
            cell=report.cell,
            alive=report.alive,
            heading=report.heading,
            field_magnitude=report.field_magnitude,
            assignment_state=report.assignment_state,
            move_tier=report.move_tier,
        )


@dataclass(frozen=True, kw_only=True)
class StepMetrics:
    """The mission's metrics at the end of a step (`gcs.metrics` curves at index `step`)."""

    step: int
    targets_found: int
    """J_T(k) with unit values (eq. 1)."""
    targets_value: float
    """J_T(k) with the targets' values (eq. 1)."""
    coverage_fraction: float
    """J_E(k), eq. (2)."""
    threat_violations: int
    """Cumulative UAV-steps inside a true threat."""
    alive: int
    """UAVs alive."""
    threats_known: int
    """Threats the swarm knows of."""
    cs_activated_step: int | None
    """Step at which the cloud server activated, if it has."""

    @classmethod
    def from_curves(
        cls,
        curves: Curves,
        step: int,
        *,
        threat_known_step: dict[int, int],
        cs_activated_step: int | None,
    ) -> StepMetrics:
        """Index `step` of the curves; threats and CS activation as known at `step`."""
        return cls(
            step=step,
            targets_found=curves.targets_found[step],
            targets_value=curves.targets_value[step],
            coverage_fraction=curves.coverage[step],
            threat_violations=curves.threat_violations[step],
            alive=curves.alive[step],
            threats_known=sum(1 for k in threat_known_step.values() if k <= step),
            cs_activated_step=(
                cs_activated_step
                if cs_activated_step is not None and cs_activated_step <= step
                else None
            ),
        )


@dataclass(frozen=True, kw_only=True)
class MissionStep:
    """Everything published for one step."""

    step: int
    vehicles: tuple[VehicleSample, ...]
    """One per UAV, in UAV order."""
    metrics: StepMetrics
    detections: tuple[Detection, ...]
    """Targets first detected at this step."""
    assignments: tuple[Assignment, ...]
    """Assignments the cloud server made at this step."""


class _HasStep(Protocol):
    @property
    def step(self) -> int: ...


_E = TypeVar("_E", bound=_HasStep)


def events_at_step(events: Sequence[_E], step: int) -> tuple[_E, ...]:
    """The events of `step` from a list in step order, read from the end (the live case)."""
    i = len(events)
    while i > 0 and events[i - 1].step >= step:
        i -= 1
    j = i
    while j < len(events) and events[j].step == step:
        j += 1
    return tuple(events[i:j])


def step_from_log(log: MissionLog, step: int, reports: Sequence[StepReport]) -> MissionStep:
    """Step `step` of a live mission, right after `log.record_step(step, reports)`."""
    s = log.scheduler
    return MissionStep(
        step=step,
        vehicles=tuple(VehicleSample.from_report(r) for r in sorted(reports, key=lambda r: r.uav)),
        metrics=StepMetrics.from_curves(
            log.metrics.curves,
            step,
            threat_known_step=log.threat_step,
            cs_activated_step=s.activated_step if s else None,
        ),
        detections=events_at_step(log.detections, step),
        assignments=events_at_step(log.assignments, step),
    )


def step_from_result(result: RunResult, step: int) -> MissionStep:
    """Step `step` of a finished run (cells and alive flags only for the vehicles)."""
    cells = result.uav_cells[step]
    alive = result.uav_alive[step]
    return MissionStep(
        step=step,
        vehicles=tuple(
            VehicleSample(uav=u, cell=(int(cells[u, 0]), int(cells[u, 1])), alive=bool(alive[u]))
            for u in range(cells.shape[0])
        ),
        metrics=StepMetrics.from_curves(
            result.curves,
            step,
            threat_known_step=result.threat_known_step,
            cs_activated_step=result.cs_activated_step,
        ),
        detections=events_at_step(result.detections, step),
        assignments=events_at_step(result.assignments, step),
    )

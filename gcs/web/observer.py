"""`gcs serve --web`: the page as one of the ground station's step observers.

Both drivers (lockstep and real time) call `step_done(step, flight)` after
step k is in `flight.log` and before the next tick goes out, and wait for it.
Here that costs one `StepView` (a few array copies and a small JSON
encoding) appended to the `MissionHistory`; the pages are sent their updates
by their own tasks (`gcs.web.server`), so a slow or stalled browser never
holds a step.

With `--web-control` the operator's commands are applied here, at the step
boundary, exactly as the MQTT observer applies its own (`gcs.mqtt.observer`):
pause holds `step_done` (so the next tick) until resume, while the station
keeps heartbeating and watching the links; disable_vehicle takes the UAV out
of the mission from step k + 1 through `Flight.drop` as a commanded failure.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from gcs.mission import StepReports
from gcs.server.roster import DropReason
from gcs.web.control import WebControl
from gcs.web.fleet import failsafe_uavs, fleet_rows, out_states
from gcs.web.frames import step_view
from gcs.web.history import MissionHistory

if TYPE_CHECKING:
    from gcs.server.flight import Flight
    from gcs.server.station import Station


class WebObserver:
    """A `gcs.server.loop.StepObserver` that records each step for the pages."""

    def __init__(self, history: MissionHistory, control: WebControl | None = None) -> None:
        self.history = history
        self.control = control
        self.station: Station | None = None
        self.disabled: set[int] = set()
        """UAVs an operator disabled from the page."""
        self._told_down: set[int] = set()

    def attach(self, station: Station, flight: Flight) -> None:
        """The mission's station and flight exist: the vehicle list can be read from now on."""
        self.station = station
        disabled = self.disabled
        self.history.fleet = lambda: fleet_rows(station, flight, disabled)
        self.history.touch()

    async def step_done(self, step: int, flight: Flight) -> None:
        """Record step `step` for the pages, then apply the operator's commands."""
        n = flight.roster.uav_count
        reports = StepReports.of([flight.last[u] for u in range(n)])
        failsafe = frozenset() if self.station is None else failsafe_uavs(self.station, flight)
        view = step_view(
            step,
            flight.log,
            reports,
            out=out_states(flight, step, self.disabled),
            failsafe=failsafe,
        )
        if self.history.status == "waiting":
            self.history.status = "running"  # the append below wakes the pages
        self.history.append(view)
        if step == flight.plan.scenario.steps:
            self.history.freeze_fleet()  # as the last step saw it, before the vehicles stop
        if self.control is not None:
            await self._boundary(step, flight, self.control)

    async def _boundary(self, step: int, flight: Flight, control: WebControl) -> None:
        mission = control.mission
        for d in flight.roster.dropouts:
            if d.uav not in self._told_down:
                self._told_down.add(d.uav)
                mission.vehicle_down(d.uav, f"{d.reason.value} at step {d.step}")
        control.apply_pending(step)
        if mission.paused:
            self.history.set_status("paused", f"operator pause after step {step}")
            while mission.paused:
                await control.arrived.wait()
                control.apply_pending(step)
            self.history.set_status("running")
        for u in mission.take_disabled():
            if flight.drop(u, step + 1, DropReason.FAILURE, "disabled from the web page"):
                self.disabled.add(u)
                self._told_down.add(u)
        if step == flight.plan.scenario.steps:
            control.end()

"""`gcs serve --mqtt`: the bridge as one of the ground station's step observers.

Both drivers of `gcs.server` (lockstep and real time) call every
`StepObserver.step_done(step, flight)` after step k is in `flight.log` and
before the next tick goes out, and wait for it. That is the step boundary of
docs/mqtt.md, so this observer publishes the step there and applies the
operator's commands there:

- pause holds `step_done` (so the next tick) until resume or abort, while the
  station keeps heartbeating and watching the links;
- abort raises `OperatorAbortError`, a `MissionError`, so `gcs serve` ends
  the mission as it ends any other aborted one (exit code 1);
- disable_vehicle takes the UAV out of the mission from step k + 1 through
  `Flight.drop` with the reason of a commanded failure, exactly as the
  lockstep treats a scenario failure; the vehicle is then reported not alive
  at its last cell;
- add_target_prior is refused: vehicles take priors only before step 0
  (docs/lockstep.md, Mission set-up), and the cloud server's are fixed.

Link status changes (lost, failed, refused) are read from the roster after
every step and published once each.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from gcs.mqtt.bridge import MqttBridge
from gcs.mqtt.control import MissionControl
from gcs.mqtt.payloads import LinkStatus, MissionStatus
from gcs.mqtt.records import step_from_log
from gcs.result import RunResult
from gcs.server.errors import MissionError
from gcs.server.roster import DropReason

if TYPE_CHECKING:
    from gcs.server.flight import Flight

SERVE_UNSUPPORTED = {
    "add_target_prior": (
        "the vehicles take priors only before step 0 (docs/lockstep.md); "
        "a mid-mission prior needs a protocol message for it"
    ),
}
"""Commands `gcs serve` refuses, and why."""

LINK_OF_DROP = {
    DropReason.FAILURE: LinkStatus.FAILED,
    DropReason.LOST: LinkStatus.LOST,
    DropReason.REFUSED: LinkStatus.REFUSED,
}
"""The link status published when the roster takes a UAV out, by reason."""


class OperatorAbortError(MissionError):
    """An operator aborted the mission over MQTT."""


class MqttObserver:
    """A `gcs.server.loop.StepObserver` that publishes each step and applies commands."""

    def __init__(self, bridge: MqttBridge) -> None:
        self.bridge = bridge
        self.control: MissionControl | None = None
        """Created at step 0, when the mission log to check priors against exists."""
        self._published_out: set[tuple[int, int]] = set()
        """(UAV, step) of the exits published."""
        self._published_back: set[tuple[int, int]] = set()
        """(UAV, step) of the returns published."""

    async def step_done(self, step: int, flight: Flight) -> None:
        """Publish step `step`, then apply the waiting commands (pausing here if asked)."""
        b = self.bridge
        info = b.info
        if self.control is None:
            self.control = MissionControl(
                info, found=flight.log.found, unsupported=SERVE_UNSUPPORTED
            )
            b.publish_mission_status(MissionStatus.RUNNING, step=step)
            for u in flight.roster.active():
                b.publish_link(info.sysid(u), LinkStatus.UP, step=step)
        control = self.control
        reports = [flight.last[u] for u in range(info.uav_count)]
        b.publish_step(step_from_log(flight.log, step, reports))
        self._publish_dropouts(flight, control)
        b.apply_commands(step, control.apply)
        if control.paused:
            b.publish_mission_status(MissionStatus.PAUSED, step=step, reason="operator pause")
            while control.paused:
                await b.wait_for_commands()
                b.apply_commands(step, control.apply)
            if control.aborted is None:
                b.publish_mission_status(MissionStatus.RUNNING, step=step)
        if control.aborted is not None:
            reason = control.aborted.reason or "operator abort"
            b.publish_mission_status(MissionStatus.ABORTED, step=step, reason=reason)
            raise OperatorAbortError(f"aborted by an operator at step {step}: {reason}")
        for u in control.take_disabled():
            if flight.drop(u, step + 1, DropReason.FAILURE):
                self._published_out.add((u, step + 1))
                b.publish_link(
                    info.sysid(u), LinkStatus.DISABLED, step=step + 1, reason="operator command"
                )

    def _publish_dropouts(self, flight: Flight, control: MissionControl) -> None:
        for d in flight.roster.dropouts:
            if (d.uav, d.step) not in self._published_out:
                self._published_out.add((d.uav, d.step))
                control.vehicle_down(d.uav, f"{d.reason.value} at step {d.step}")
                self.bridge.publish_link(
                    d.sysid, LINK_OF_DROP[d.reason], step=d.step, reason=d.reason.value
                )
            if d.back is not None and (d.uav, d.back) not in self._published_back:
                self._published_back.add((d.uav, d.back))
                control.vehicle_up(d.uav)
                self.bridge.publish_link(d.sysid, LinkStatus.UP, step=d.back, reason="re-admitted")

    def finish(self, result: RunResult) -> None:
        """After the last step: the retained summary, then status finished."""
        if self.control is not None:
            self.control.end()
        self.bridge.publish_summary(result.summary())
        self.bridge.publish_mission_status(MissionStatus.FINISHED, step=result.scenario.steps)

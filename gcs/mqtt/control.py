"""The operator's side of a mission: what the commands applied so far have asked for.

Pure state, no I/O: the ground station calls `apply` at a step boundary
(through `MqttBridge.apply_commands`) and then reads `paused`, `aborted`,
`take_disabled()` and `take_priors()` to act on them at the next step. `apply`
checks everything before it changes anything, so a refused command leaves the
state exactly as it was.

A driver that cannot do something (the replay of a finished run cannot add a
prior to it) names it in `unsupported`, and such commands are refused with
that reason rather than accepted and ignored.
"""

from __future__ import annotations

from collections.abc import Mapping

from gcs.mqtt.commands import Abort, Action, AddTargetPrior, DisableVehicle, Pause, Resume
from gcs.mqtt.errors import CommandError
from gcs.mqtt.info import MissionInfo
from scenarios.priors import TargetPrior, scenario_priors


class MissionControl:
    """Pause, abort, disabled vehicles and added priors of one mission."""

    def __init__(
        self,
        info: MissionInfo,
        *,
        found: Mapping[int, int] | None = None,
        unsupported: Mapping[str, str] | None = None,
    ) -> None:
        """`found`: target id -> step found, read live (e.g. `MissionLog.found`)."""
        self.info = info
        self.paused = False
        self.aborted: Abort | None = None
        self.ended = False
        """Set by `end()`: the mission flew its last step or was aborted."""
        self.disabled: dict[int, int] = {}
        """UAV index -> step boundary it was disabled at (by an operator)."""
        self.down: dict[int, str] = {}
        """UAV index -> why it is out of the mission (lost, failed), told by the driver."""
        self.prior_ids = {p.target_id for p in scenario_priors(info.scenario)}
        self._found = found if found is not None else {}
        self._unsupported = dict(unsupported or {})
        self._new_disabled: list[int] = []
        self._new_priors: list[TargetPrior] = []

    def apply(self, action: Action, step: int) -> None:
        """Apply one command at the boundary after `step`, or raise CommandError."""
        reason = self._unsupported.get(action.name)
        if reason is not None:
            raise CommandError(f"{action.name}: {reason}")
        if self.ended or self.aborted is not None:
            raise CommandError("the mission has ended")
        match action:
            case Pause():
                if self.paused:
                    raise CommandError("already paused")
                self.paused = True
            case Resume():
                if not self.paused:
                    raise CommandError("not paused")
                self.paused = False
            case Abort():
                self.aborted = action
                self.paused = False
            case AddTargetPrior():
                self._add_prior(action)
            case DisableVehicle():
                self._disable(action, step)

    def _add_prior(self, action: AddTargetPrior) -> None:
        t = action.target_id
        if t in self.prior_ids:
            raise CommandError(f"target {t} already has a prior")
        if t in self._found:
            raise CommandError(f"target {t} was already found at step {self._found[t]}")
        self.prior_ids.add(t)
        self._new_priors.append(action.to_prior())

    def _disable(self, action: DisableVehicle, step: int) -> None:
        u = action.uav
        if u in self.disabled:
            raise CommandError(f"vehicle {action.sysid} is already disabled")
        if u in self.down:
            raise CommandError(f"vehicle {action.sysid} is already out: {self.down[u]}")
        self.disabled[u] = step
        self._new_disabled.append(u)

    def vehicle_down(self, uav: int, why: str) -> None:
        """The driver took UAV `uav` out (lost link, scenario failure); it cannot be disabled."""
        self.down.setdefault(uav, why)

    def vehicle_up(self, uav: int) -> None:
        """UAV `uav` is in the mission again (re-admitted after it was lost)."""
        self.down.pop(uav, None)

    def end(self) -> None:
        """No more steps: every later command is refused."""
        self.ended = True
        self.paused = False

    def take_disabled(self) -> list[int]:
        """UAV indices disabled since the last call, to fail from the next step."""
        out, self._new_disabled = self._new_disabled, []
        return out

    def take_priors(self) -> list[TargetPrior]:
        """Priors added since the last call, to send to the vehicles and the cloud server."""
        out, self._new_priors = self._new_priors, []
        return out

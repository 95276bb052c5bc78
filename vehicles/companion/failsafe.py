"""The ground-station failsafe of a real autopilot, driven by its companion.

Charter: the companion hears the ground station (its HEARTBEATs, SYSID_MYGCS)
and the autopilot (its HEARTBEAT's mode); `CompanionFailsafe` runs the same
`vehicles.mavlink.failsafe.GcsFailsafe` as the simulated vehicle and commands
what it decides with a standard command, MAV_CMD_DO_SET_MODE (COMMAND_LONG,
acknowledged, retried): CIRCLE after the short timeout, RTL after the long
one, the mode it had back when the ground station returns during the short
stage. So a real ArduPlane behaves on the loss of the ground station as the
simulated vehicles do, whatever its own FS_GCS_ENABL (ArduPlane's default, 0,
is off; docs/hardware.md says how the two fit).

The mode a failsafe decides from is the autopilot's own, as its latest
HEARTBEAT says; no HEARTBEAT yet, no decision. Sans I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from protocol import ardupilot
from protocol.ardupilot import PlaneMode
from protocol.codec import MavlinkMessage
from protocol.command import CommandDone, CommandLong, CommandManager
from protocol.sansio import RetryPolicy, Send
from vehicles.mavlink.failsafe import Cleared, Entered, FailsafeParams, GcsFailsafe, Stage


@dataclass(frozen=True, slots=True)
class ModeRefused:
    """Event: the autopilot did not take the failsafe's mode."""

    mode: PlaneMode
    outcome: str


FailsafeEvent = Entered | Cleared | ModeRefused


class CompanionFailsafe:
    """Loss of the ground station, for the autopilot beside us."""

    def __init__(
        self,
        *,
        params: FailsafeParams,
        sysid: int,
        autopilot_component: int,
        source_component: int,
        ack_policy: RetryPolicy,
    ) -> None:
        self.watch = GcsFailsafe(params)
        self.sysid = sysid
        self.autopilot_component = autopilot_component
        self._commands = CommandManager(
            policy=ack_policy, source_system=sysid, source_component=source_component
        )
        self._request: CommandLong | None = None
        self._events: list[FailsafeEvent] = []

    @property
    def stage(self) -> Stage:
        """How long the ground station has been silent."""
        return self.watch.stage

    @property
    def deadline_s(self) -> float | None:
        """When `poll` next has work."""
        times = [t for t in (self.watch.deadline_s, self._commands.deadline_s) if t is not None]
        return min(times, default=None)

    def take_events(self) -> list[FailsafeEvent]:
        """Stages entered and left, and refusals, since the last call."""
        events, self._events = self._events, []
        return events

    def heard(self, now_s: float, mode: int | None) -> list[Send]:
        """The ground station's HEARTBEAT; `mode` is the autopilot's (None: not known)."""
        cleared = self.watch.heard(now_s, _plane_mode(mode))
        if cleared is None:
            return []
        self._events.append(cleared)
        return self._set(cleared.mode, now_s)

    def poll(self, now_s: float, mode: int | None) -> list[Send]:
        """Stages reached by `now_s`; command resends."""
        out = self._handle(self._commands.poll(now_s))
        if mode is None:
            return out  # no word from the autopilot yet: nothing to decide from
        entered = self.watch.poll(now_s, _plane_mode(mode))
        if entered is not None:
            self._events.append(entered)
            out.extend(self._set(entered.mode, now_s))
        return out

    def receive(self, msg: MavlinkMessage, now_s: float) -> list[Send]:
        """A message from the autopilot (its COMMAND_ACKs matter)."""
        return self._handle(self._commands.receive(msg, now_s))

    def _set(self, mode: PlaneMode | None, now_s: float) -> list[Send]:
        if mode is None:
            return []
        self._request = ardupilot.set_mode(
            self.sysid, mode, target_component=self.autopilot_component
        )
        return self._handle(self._commands.submit(self._request, now_s))

    def _handle(self, actions: Sequence[object]) -> list[Send]:
        out: list[Send] = []
        for action in actions:
            if isinstance(action, Send):
                out.append(action)
            elif (
                isinstance(action, CommandDone)
                and action.request is self._request
                and not action.outcome.accepted
            ):
                mode = PlaneMode(int(action.request.param2))
                self._events.append(ModeRefused(mode, action.outcome.name))
        return out


def _plane_mode(mode: int | None) -> PlaneMode:
    """ArduPlane's mode of that number (an unknown one counts as a pilot's mode, MANUAL)."""
    try:
        return PlaneMode(mode) if mode is not None else PlaneMode.MANUAL
    except ValueError:
        return PlaneMode.MANUAL

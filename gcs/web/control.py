"""Operator commands from the page (`gcs serve --web-control`), applied at step boundaries.

The commands and their fields are the MQTT bridge's (docs/mqtt.md): a
command is POSTed to `/api/command/<name>` with the JSON object an MQTT
client would publish to `<prefix>cmd/<name>`, and is checked by the same
parser (`gcs.mqtt.commands.parse_command`) and applied by the same
`MissionControl`, so both ways of commanding a mission refuse the same things
for the same reasons. The page offers pause, resume and disable_vehicle; the
rest are refused with a reason.

A command waits in `pending` for the next step boundary, where the web
observer calls `apply_pending`; the request that sent it gets the outcome
(the step it was applied at, or the refusal) through its future.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass

from gcs.mqtt.commands import Action, Command, Ignored, parse_command
from gcs.mqtt.control import MissionControl
from gcs.mqtt.errors import CommandError
from gcs.mqtt.info import MissionInfo
from gcs.mqtt.topics import Topics, default_prefix

WEB_COMMANDS = ("pause", "resume", "disable_vehicle")
"""What the page can ask for."""

_NOT_ON_THE_PAGE = "not offered on the web page (use the MQTT bridge, docs/mqtt.md)"
WEB_UNSUPPORTED = {
    "abort": _NOT_ON_THE_PAGE,
    "add_target_prior": (
        "the vehicles take priors only before step 0 (docs/lockstep.md); "
        "a mid-mission prior needs a protocol message for it"
    ),
}
"""Commands the page refuses, and why."""


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """How one command went."""

    applied_at_step: int | None
    """The step boundary it was applied at; None when refused."""
    error: str | None = None
    """Why it was refused."""


class WebControl:
    """The commands sent from the page, waiting for a step boundary."""

    def __init__(self, info: MissionInfo) -> None:
        self.info = info
        self.mission = MissionControl(info, unsupported=WEB_UNSUPPORTED)
        self.topics = Topics(default_prefix(info.mission_id))
        self.pending: list[tuple[Action, asyncio.Future[Outcome]]] = []
        self.arrived = asyncio.Event()
        """Set when a command arrives (a paused observer waits on it)."""

    def parse(self, name: str, payload: bytes) -> Action:
        """The command `name` with JSON `payload`, checked (raises CommandError)."""
        parsed = parse_command(self.info, self.topics, name, payload)
        if isinstance(parsed, Ignored):
            raise CommandError(parsed.why)
        if not isinstance(parsed, Command):
            raise CommandError(parsed.reason)
        return parsed.action

    def submit(self, action: Action) -> asyncio.Future[Outcome]:
        """Queue `action` for the next boundary; the future says how it went."""
        future: asyncio.Future[Outcome] = asyncio.get_running_loop().create_future()
        if self.mission.ended:
            future.set_result(Outcome(applied_at_step=None, error="the mission has ended"))
            return future
        self.pending.append((action, future))
        self.arrived.set()
        return future

    def apply_pending(self, step: int) -> None:
        """Apply every waiting command at the boundary after `step`, in order of arrival."""
        pending, self.pending = self.pending, []
        self.arrived.clear()
        for action, future in pending:
            try:
                self.mission.apply(action, step)
                outcome = Outcome(applied_at_step=step)
            except CommandError as exc:
                outcome = Outcome(applied_at_step=None, error=exc.reason)
            if not future.done():  # the request may have given up waiting
                future.set_result(outcome)

    def end(self) -> None:
        """No more boundaries: refuse what waits and all that comes."""
        self.mission.end()
        pending, self.pending = self.pending, []
        for _, future in pending:
            if not future.done():
                future.set_result(Outcome(applied_at_step=None, error="the mission has ended"))

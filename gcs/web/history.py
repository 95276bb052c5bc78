"""Everything a page can be sent: the mission, every recorded step, its status, its end.

One `MissionHistory` per mission, shared by all pages. A driver appends each
step's `StepView` as it is recorded (`gcs serve`), or all of them before the
first page connects (`gcs replay`, `gcs simulate --web`). Appending costs
the driver one small JSON encoding (the light record); the heavy part of a
step (its heat layer and sub-areas) is encoded only when a page asks for it,
once, and then kept.

Pages are woken through `subscribe()`: one `asyncio.Event` each, set by every
change. Nothing here waits or sends, so the driver never blocks on a page.
"""

from __future__ import annotations

import asyncio
import base64
import json
from collections.abc import Callable

from gcs.web.frames import Json, StepView

FleetSource = Callable[[], list[Json]]
"""Returns the vehicle list now (link state, last heartbeat, mode, armed): the live station's."""

STATUSES = ("waiting", "running", "paused", "finished", "aborted", "replay")
"""What the mission is doing: waiting for its first step (discovery, set-up), flying, paused
by an operator, done, ended early, or a finished mission being replayed."""


def encode(payload: object) -> str:
    """Compact JSON (no NaN: the frames hold None instead)."""
    return json.dumps(payload, separators=(",", ":"), allow_nan=False)


class MissionHistory:
    """The mission's record for the pages."""

    def __init__(self, mission: Json, *, partition: Json | None, status: str = "waiting") -> None:
        self.mission = mission
        """`frames.mission_record`, plus the partition."""
        self.partition = partition
        self.status = status
        self.reason: str | None = None
        """Why the status is what it is (an abort's error, an operator's pause)."""
        self.summary: Json | None = None
        """`RunResult.summary()` once the mission is done."""
        self.views: list[StepView] = []
        self.records: list[str] = []
        """The light record of every step, encoded."""
        self.fleet: FleetSource | None = None
        """The live vehicle list, if there is one (`gcs serve`)."""
        self.version = 0
        self._frozen = False
        """Counts the changes: a page whose last update was built at this version is current."""
        self._heavy: dict[int, str] = {}
        self._events: set[asyncio.Event] = set()

    @property
    def steps(self) -> int:
        """Steps recorded so far."""
        return len(self.views)

    def append(self, view: StepView) -> None:
        """Step `view.step` was recorded (steps come in order, from 0)."""
        if view.step != len(self.views):
            raise ValueError(f"step {view.step} after {len(self.views)} steps")
        self.views.append(view)
        self.records.append(encode(view.record))
        self._wake()

    def set_status(self, status: str, reason: str | None = None) -> None:
        """The mission's status changed."""
        if status not in STATUSES:
            raise ValueError(f"status {status!r} (one of {', '.join(STATUSES)})")
        self.status = status
        self.reason = reason
        self._wake()

    def finish(
        self, summary: Json | None, status: str = "finished", reason: str | None = None
    ) -> None:
        """The mission is over: its summary (None when it was aborted), the last status."""
        self.freeze_fleet()
        self.summary = summary
        self.set_status(status, reason)

    def freeze_fleet(self) -> None:
        """Read the live vehicle list one last time and keep it (the station is closing)."""
        if self.fleet is not None and not self._frozen:
            rows = self.fleet()
            self.fleet = lambda: rows
            self._frozen = True

    def touch(self) -> None:
        """Something outside the steps changed (the live fleet): wake the pages."""
        self._wake()

    def subscribe(self) -> asyncio.Event:
        """An event set at every change, until `unsubscribe`."""
        event = asyncio.Event()
        event.set()
        self._events.add(event)
        return event

    def unsubscribe(self, event: asyncio.Event) -> None:
        """Stop waking `event`."""
        self._events.discard(event)

    def _wake(self) -> None:
        self.version += 1
        for event in self._events:
            event.set()

    # --- what is sent -------------------------------------------------------------

    def mission_message(self) -> str:
        """The first message to a page."""
        return encode({"type": "mission", **self.mission, "partition": self.partition})

    def heavy(self, step: int) -> str:
        """The heat layer and sub-areas of `step`, encoded once (raises IndexError)."""
        hit = self._heavy.get(step)
        if hit is None:
            view = self.views[step]
            hit = encode(
                {
                    "step": step,
                    "layer": base64.b64encode(view.layer).decode("ascii"),
                    "subareas": None if view.subareas is None else view.subareas.to_json(),
                }
            )
            self._heavy[step] = hit
        return hit

    def update_message(self, first: int) -> str:
        """Steps `first` .. now, the heavy part of the last one, the status, fleet, summary."""
        last = len(self.records) - 1
        heavy = self.heavy(last) if last >= 0 and last >= first else "null"
        fleet = "null" if self.fleet is None else encode(self.fleet())
        status = encode({"status": self.status, "reason": self.reason})
        summary = "null" if self.summary is None else encode(self.summary)
        return (
            f'{{"type":"update","first":{first},"steps":[{",".join(self.records[first:])}],'
            f'"heavy":{heavy},"state":{status},"fleet":{fleet},"summary":{summary}}}'
        )

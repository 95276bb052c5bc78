"""The live status line on a terminal: step, vehicles alive, targets found, coverage, assignments.

One line, rewritten in place (carriage return and erase-line), at most
`min_interval_s` apart so a fast lockstep run does not spend its time
printing. Log records go through `StatusLine.handler`, which erases the line,
prints the record and lets the next update redraw it, so warnings such as a
lost link stay readable above the status line.

When stderr is not a terminal (a log file, a service, a test) there is no
line to rewrite: `LoggedProgress` logs the same text as a record every
`period_s` instead, so a long mission is never silent.
"""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from gcs.server.flight import Flight

_ERASE = "\r\x1b[K"
_log = logging.getLogger("gcs.server")

PROGRESS_PERIOD_S = 10.0
"""How often `LoggedProgress` logs the mission's progress."""


class StatusLine:
    """A `StepObserver` that keeps one line of progress on a terminal."""

    def __init__(self, stream: TextIO, *, min_interval_s: float = 0.1) -> None:
        self.stream = stream
        self.min_interval_s = min_interval_s
        self._last_s = -float("inf")
        self._shown = False

    async def step_done(self, step: int, flight: Flight) -> None:
        """Redraw the line if enough time has passed (always at the last step)."""
        now = time.monotonic()
        last = step == flight.plan.scenario.steps
        if not last and now - self._last_s < self.min_interval_s:
            return
        self._last_s = now
        self.stream.write(_ERASE + self.text(step, flight))
        self.stream.flush()
        self._shown = True

    @staticmethod
    def text(step: int, flight: Flight) -> str:
        """The status line after `step`."""
        s = flight.plan.scenario
        c = flight.log.metrics.curves
        alive = c.alive[-1] if c.alive else len(flight.roster.active())
        coverage = 100.0 * c.coverage[-1] if c.coverage else 0.0
        found = c.targets_found[-1] if c.targets_found else 0
        return (
            f"step {step}/{s.steps}  vehicles {alive}/{s.uavs.count}  "
            f"targets {found}/{len(s.targets)}  coverage {coverage:.1f} %  "
            f"assignments {len(flight.log.assignments)}"
        )

    def clear(self) -> None:
        """Erase the line (before the summary is printed)."""
        if self._shown:
            self.stream.write(_ERASE)
            self.stream.flush()
            self._shown = False

    def handler(self, formatter: logging.Formatter) -> logging.Handler:
        """A logging handler that prints records above the status line."""
        line = self

        class _Handler(logging.Handler):
            def emit(self, record: logging.LogRecord) -> None:
                try:
                    text = self.format(record)
                except Exception:  # a logging handler must never raise
                    self.handleError(record)
                    return
                line.clear()
                line.stream.write(text + "\n")
                line.stream.flush()

        h = _Handler()
        h.setFormatter(formatter)
        return h


class LoggedProgress:
    """A `StepObserver` that logs the status line's text every `period_s` (and at the end)."""

    def __init__(self, *, period_s: float = PROGRESS_PERIOD_S) -> None:
        self.period_s = period_s
        self._last_s: float | None = None

    async def step_done(self, step: int, flight: Flight) -> None:
        """Log the progress if `period_s` has passed since the first step or the last line."""
        now = time.monotonic()
        if self._last_s is None:
            self._last_s = now
        if now - self._last_s < self.period_s and step != flight.plan.scenario.steps:
            return
        self._last_s = now
        _log.info("%s", StatusLine.text(step, flight))

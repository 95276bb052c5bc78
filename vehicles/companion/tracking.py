"""The planner's steps meet the aircraft: is it on the plan, and what does it sense.

Charter: `AircraftHooks` are the lockstep planner's `StepHooks` in companion
mode. The planner decides each step from the cell it planned for the step
before (which it reported, so that every vehicle and the ground station
decide from the same snapshot); the aircraft, commanded to fly there, should
be in that cell or on its way into it. While the autopilot's GLOBAL_POSITION_INT
lies within `tolerance_cells` of the plan, the plan stands. Farther (a gust, a
refused command, a pilot's detour, a late start), the step makes no move and
reports where the aircraft really is, with its course: the next step plans from
there. A step senses at the cell it reports: the plan's while the aircraft is on
it (the aircraft gets there within the step), the aircraft's own after a fix.
So an aircraft that follows the plan makes exactly the simulated vehicle's
steps, detections included.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from vehicles.companion.autopilot import AutopilotView
from vehicles.companion.detections import Sensor
from vehicles.knowledge import SwarmKnowledge
from vehicles.mavlink.lockstep import Cell, MissionRun, Outgoing

_log = logging.getLogger("vehicles.companion")


def chebyshev(a: Cell, b: Cell) -> int:
    """Grid distance in moves of one cell, diagonals included."""
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


class AircraftHooks:
    """Position fixes and sensing for a planner flying beside an autopilot."""

    def __init__(
        self,
        view: AutopilotView,
        sensor: Sensor,
        *,
        tolerance_cells: int,
        clock: Callable[[], float],
    ) -> None:
        self.view = view
        self.sensor = sensor
        self.tolerance_cells = tolerance_cells
        self.clock = clock
        """The companion's notion of now (the time of the message being handled)."""
        self.fixes = 0
        """Steps that took the aircraft's position instead of the plan."""
        self.blind_steps = 0
        """Steps run without a fresh position from the autopilot (the plan stood)."""

    def position_fix(self, run: MissionRun, step: int) -> tuple[Cell, int] | None:
        fix = self.view.fix(self.clock())
        if fix is None:
            self.blind_steps += 1
            return None
        seat = run.only
        if chebyshev(fix.cell, seat.cell) <= self.tolerance_cells:
            return None
        self.fixes += 1
        heading = seat.heading if fix.heading is None else fix.heading
        _log.info(
            "vehicle %d step %d: the aircraft is in cell %s, the plan in %s: planning from the "
            "aircraft",
            seat.sysid,
            step,
            fix.cell,
            seat.cell,
        )
        return fix.cell, heading

    def sense(
        self, run: MissionRun, step: int, knowledge: SwarmKnowledge
    ) -> tuple[list[Outgoing], list[Outgoing]]:
        return self.sensor.sense(run, step, knowledge, run.only.cell)

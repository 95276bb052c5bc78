"""What the ground station refuses in a vehicle's report, before anything records it.

The server's boundary for report contents: every private message of this
mission from a vehicle of the mission is checked here (`ReportCheck.message`)
before `StepCollector` files it, and a complete report once more
(`ReportCheck.report`) before it becomes a `StepReport` for `MissionLog`. The
metrics and the cloud server then only ever see values they can hold: a
target id the scenario has, at most as many detections as there are targets,
positions inside the area, a threat the scenario has with a finite radius.

A refused message is counted by reason (`ReportCheck.counts`, serve.json's
`refused`) and its sender leaves the mission as refused, with the reason: a
vehicle that reports the impossible cannot be trusted for the rest of it, and
its report could never be completed anyway. Since a vehicle's packets are only
accepted from its registered address (and, with signing, only signed), a
refusal here means that vehicle is broken, never that a third party spoke.

Reasons (the keys of `counts`):

- ``unknown_target``: a detection of a target id the scenario does not have;
- ``too_many_detections``: a status counting more detections than targets,
  or more threats than the scenario has;
- ``out_of_area``: a status cell outside the grid, a detection outside the
  area, a threat whose disc does not reach the area;
- ``unknown_threat``: a threat id the scenario does not have;
- ``bad_threat``: a threat with a radius that is not finite and positive;
- ``far_detection``: a detection farther from the reporting vehicle's cell
  than any sensor of the mission could see (twice the sensor radius and two
  cell diagonals: generous for a companion's payload, a fraction of the area).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable

from protocol.geo import GridGeo
from protocol.messages import PlannerStatus, PrivateMessage, TargetDetection, ThreatDetection
from scenarios.model import Scenario

REASONS = (
    "unknown_target",
    "too_many_detections",
    "out_of_area",
    "unknown_threat",
    "bad_threat",
    "far_detection",
)
"""Every reason a report is refused for, as counted."""
_ROUNDING_KM = 0.001
"""Slack for a detection on the area's edge: degE7 and the geodesy round by millimetres."""


class ReportCheck:
    """The checks of one mission's reports, and the count of what they refused."""

    def __init__(self, scenario: Scenario, geo: GridGeo) -> None:
        self.scenario = scenario
        self.geo = geo
        self._targets = frozenset(t.id for t in scenario.targets)
        self._threats = frozenset(t.id for t in scenario.threats)
        a = scenario.area
        diagonal_km = math.hypot(a.size_km_x / a.cells_x, a.size_km_y / a.cells_y)
        self.max_detection_km = 2.0 * scenario.sensor_radius_km + 2.0 * diagonal_km
        """How far from its vehicle's cell a detection may lie."""
        self.counts: Counter[str] = Counter()
        """Refused messages and reports by reason."""

    def message(self, message: PrivateMessage) -> str | None:
        """Why `message` (one of this mission's, from a vehicle of it) is refused, or None.

        A refusal is counted.
        """
        match message:
            case PlannerStatus():
                found = self._status(message)
            case TargetDetection():
                found = self._target(message)
            case ThreatDetection():
                found = self._threat(message)
            case _:
                found = None
        return self._count(found)

    def report(self, status: PlannerStatus, targets: Iterable[TargetDetection]) -> str | None:
        """Why a complete report (its status and detections) is refused, or None; counted."""
        area = self.scenario.area  # the cell's centre (`scenarios.grid.cell_centres_km`'s
        # arithmetic, in Python floats: a numpy call per report cost more than the check)
        here = ((status.cell_x + 0.5) * area.cell_km_x, (status.cell_y + 0.5) * area.cell_km_y)
        for t in targets:
            x_km, y_km = self.geo.latlon_to_km(t.lat_deg, t.lon_deg)
            far_km = math.hypot(x_km - here[0], y_km - here[1])
            if far_km > self.max_detection_km:
                return self._count(
                    (
                        "far_detection",
                        f"target {t.target_id} reported {far_km:.2f} km from the vehicle's "
                        f"cell ({status.cell_x}, {status.cell_y}) at step {status.step}; no "
                        f"sensor of the mission sees beyond {self.max_detection_km:.2f} km",
                    )
                )
        return None

    @property
    def total(self) -> int:
        """Every refusal so far."""
        return sum(self.counts.values())

    def _count(self, found: tuple[str, str] | None) -> str | None:
        if found is None:
            return None
        reason, text = found
        self.counts[reason] += 1
        return f"{reason}: {text}"

    def _status(self, s: PlannerStatus) -> tuple[str, str] | None:
        a = self.scenario.area
        if not (0 <= s.cell_x < a.cells_x and 0 <= s.cell_y < a.cells_y):
            return (
                "out_of_area",
                f"step {s.step} status at cell ({s.cell_x}, {s.cell_y}), outside the "
                f"{a.cells_x} x {a.cells_y} grid",
            )
        if s.detection_count > len(self._targets) or s.threat_count > len(self._threats):
            return (
                "too_many_detections",
                f"step {s.step} status counts {s.detection_count} detections and "
                f"{s.threat_count} threats; the scenario has {len(self._targets)} targets "
                f"and {len(self._threats)} threats",
            )
        return None

    def _target(self, t: TargetDetection) -> tuple[str, str] | None:
        if t.target_id not in self._targets:
            return ("unknown_target", f"step {t.step} detection of target id {t.target_id}")
        if not self._inside(t.lat_deg, t.lon_deg, margin_km=_ROUNDING_KM):
            return (
                "out_of_area",
                f"step {t.step} detection of target {t.target_id} at "
                f"{t.lat_deg:.6f}, {t.lon_deg:.6f}, outside the area",
            )
        return None

    def _threat(self, h: ThreatDetection) -> tuple[str, str] | None:
        if h.threat_id not in self._threats:
            return ("unknown_threat", f"step {h.step} threat id {h.threat_id}")
        if not (math.isfinite(h.radius_m) and h.radius_m > 0):
            return ("bad_threat", f"step {h.step} threat {h.threat_id} radius {h.radius_m!r} m")
        if not self._inside(h.lat_deg, h.lon_deg, margin_km=h.radius_m / 1000.0):
            return (
                "out_of_area",
                f"step {h.step} threat {h.threat_id} centred at {h.lat_deg:.6f}, "
                f"{h.lon_deg:.6f}: its disc does not reach the area",
            )
        return None

    def _inside(self, lat_deg: float, lon_deg: float, *, margin_km: float) -> bool:
        a = self.scenario.area
        x_km, y_km = self.geo.latlon_to_km(lat_deg, lon_deg)
        return (
            math.isfinite(x_km)
            and math.isfinite(y_km)
            and -margin_km <= x_km <= a.size_km_x + margin_km
            and -margin_km <= y_km <= a.size_km_y + margin_km
        )

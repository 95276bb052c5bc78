"""The ground station's record of a mission, shared by the simulator and `gcs serve`.

Each iteration the ground station receives every UAV's report as one
`StepReports` table (in the simulator, built from the onboard step in the same
loop; over MAVLink, from the vehicles' private messages, one `StepReport` row
per vehicle). `MissionLog.record_step` then does exactly what the cloud server
does with them: the first report of a target is its detection (lowest UAV
index first), new threats become known, the metrics are recorded, and the
scheduler (HL-APF's or the horizon planner's) updates its search map and returns the new
assignments. Both drivers go through this one class, which is why their
results can be compared field by field.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from gcs.cs import Assignment, CsSnapshot, make_scheduler
from gcs.metrics import MissionMetrics
from gcs.result import Detection, RunResult
from protocol.states import AssignmentState, Planner
from scenarios.grid import sensed_threat
from scenarios.model import Scenario, ThreatSpec
from scenarios.priors import scenario_priors

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

FALLBACK_TIERS = {
    "separation": (1, 3, 5),
    "not_viable": (2, 3),
    "beyond_turn_limit": (4, 5),
    "stuck": (99,),
}
"""Which move tiers (`vehicles.airframe`) count as which constraint fallback."""
_FALLBACK_INDEX = {name: np.array(tiers, dtype=np.int64) for name, tiers in FALLBACK_TIERS.items()}
"""The tiers of each fallback, to index a histogram of tiers (a tier may count in two)."""


@dataclass(frozen=True, kw_only=True)
class Sighting:
    """A target a UAV saw at a step, which its knowledge did not hold as found."""

    uav: int
    """UAV index."""
    target_id: int
    """Target label."""
    position_km: tuple[float, float]
    """Where the target was seen (records only), km."""


@dataclass(frozen=True, kw_only=True)
class ThreatSighting:
    """A threat a UAV sensed at a step, which its knowledge did not hold."""

    uav: int
    """UAV index."""
    threat: ThreatSpec
    """The threat's circle as the UAV reported it."""


@dataclass(frozen=True, kw_only=True)
class StepReport:
    """What one UAV tells the ground station about iteration `step` (one vehicle's row)."""

    uav: int
    """UAV index (system id minus the first system id)."""
    cell: tuple[int, int]
    """Cell after this step's move."""
    heading: int
    """Heading index after the move."""
    alive: bool
    """False once the UAV failed or was lost."""
    field_magnitude: float
    """|F_i| of this step's decision (0 at iteration 0)."""
    assignment_state: AssignmentState
    """CS_flag after this step's release check."""
    move_tier: int
    """Constraint tier of this step's move (0: all constraints met; -1: no move)."""
    targets: tuple[Sighting, ...] = ()
    threats: tuple[ThreatSighting, ...] = ()


def late_report(last: StepReport) -> StepReport:
    """A UAV whose report of a step is late, in real time: where it last reported, alive, no
    new sightings, its assignment kept if it was flying one (`gcs.server.loop.UntilDeadline`,
    and `gcs check` auditing it)."""
    held = last.assignment_state is AssignmentState.ACTIVE
    return replace(
        last,
        assignment_state=AssignmentState.ACTIVE if held else AssignmentState.NONE,
        targets=(),
        threats=(),
    )


@dataclass(slots=True, kw_only=True)
class StepReports:
    """Every UAV's report of one iteration, as columns (row u is UAV u)."""

    cells: IntArray
    """(N, 2) cell after the move."""
    headings: IntArray
    """(N,) heading index after the move."""
    alive: BoolArray
    """(N,) alive flags."""
    field_magnitude: FloatArray
    """(N,) |F_i| of the decision (0 at iteration 0)."""
    assignment_state: IntArray
    """(N,) `AssignmentState` after the release check."""
    move_tier: IntArray
    """(N,) constraint tier of the move (-1: no move)."""
    targets: tuple[Sighting, ...] = ()
    """Targets seen, by UAV and then target id."""
    threats: tuple[ThreatSighting, ...] = ()
    """Threats sensed, by UAV and then threat id."""

    @classmethod
    def of(cls, reports: list[StepReport]) -> StepReports:
        """The table of one row per UAV 0..N-1 (any order)."""
        rows = sorted(reports, key=lambda r: r.uav)
        if [r.uav for r in rows] != list(range(len(rows))):
            raise ValueError(f"expected one report per UAV 0..{len(rows) - 1}")
        return cls(
            cells=np.array([r.cell for r in rows], dtype=np.int64).reshape(-1, 2),
            headings=np.array([r.heading for r in rows], dtype=np.int64),
            alive=np.array([r.alive for r in rows], dtype=bool),
            field_magnitude=np.array([r.field_magnitude for r in rows], dtype=np.float64),
            assignment_state=np.array([int(r.assignment_state) for r in rows], dtype=np.int64),
            move_tier=np.array([r.move_tier for r in rows], dtype=np.int64),
            targets=tuple(t for r in rows for t in sorted(r.targets, key=lambda t: t.target_id)),
            threats=tuple(h for r in rows for h in sorted(r.threats, key=lambda h: h.threat.id)),
        )

    def row(self, uav: int) -> StepReport:
        """UAV `uav`'s report as a row."""
        return StepReport(
            uav=uav,
            cell=(int(self.cells[uav, 0]), int(self.cells[uav, 1])),
            heading=int(self.headings[uav]),
            alive=bool(self.alive[uav]),
            field_magnitude=float(self.field_magnitude[uav]),
            assignment_state=AssignmentState(int(self.assignment_state[uav])),
            move_tier=int(self.move_tier[uav]),
            targets=tuple(t for t in self.targets if t.uav == uav),
            threats=tuple(h for h in self.threats if h.uav == uav),
        )


class MissionLog:
    """The ground station's knowledge and records of one mission."""

    def __init__(self, scenario: Scenario, planner: Planner, seed: int) -> None:
        n = scenario.uavs.count
        self.scenario = scenario
        self.planner = planner
        self.seed = seed
        priors = scenario_priors(scenario)
        self.scheduler = make_scheduler(planner, scenario, priors)
        self.metrics = MissionMetrics(scenario)
        self.found: dict[int, int] = {}
        self.threats: dict[int, ThreatSpec] = {}
        self.threat_step: dict[int, int] = {}
        self.detections: list[Detection] = []
        self.assignments: list[Assignment] = []
        self.failures: list[tuple[int, int]] = []
        self.rejoins: list[tuple[int, int]] = []
        """(UAV, step) of each UAV alive again after it was out (an outage, a rejoin)."""
        self.fallbacks = dict.fromkeys(FALLBACK_TIERS, 0)
        self.cells = np.zeros((scenario.steps + 1, n, 2), dtype=np.int64)
        self.alive = np.zeros((scenario.steps + 1, n), dtype=bool)
        self._was_alive = np.ones(n, dtype=bool)
        self._all_alive = True
        self._found_ids: frozenset[int] = frozenset()
        self._known_threats: tuple[ThreatSpec, ...] = ()

    def record_step(self, step: int, reports: StepReports) -> list[Assignment]:
        """Absorb every UAV's report of `step`; return the cloud server's new assignments."""
        n = self.scenario.uavs.count
        if reports.cells.shape != (n, 2):
            raise ValueError(f"step {step}: expected reports of {n} UAVs")
        cells = reports.cells
        alive = reports.alive
        self._absorb_alive(step, alive)
        new_ids = self._absorb_sightings(step, reports)
        everyone = self._all_alive  # then the live rows are all the rows
        if step > 0:
            self._count_fallbacks(reports.move_tier if everyone else reports.move_tier[alive])
        live_cells = np.ascontiguousarray(cells if everyone else cells[alive], dtype=np.int64)
        self.metrics.record(step, live_cells, sorted(new_ids) if new_ids else [], self.threats)
        self.cells[step] = cells
        self.alive[step] = alive
        if self.scheduler is None:
            return []
        snap = CsSnapshot(
            step=step,
            cells=cells,
            field_magnitude=reports.field_magnitude,
            assignment_state=reports.assignment_state,
            alive=alive,
            detected_target_ids=self._found_ids,
            threats=self._known_threats,
            live_cells=live_cells,
        )
        out = self.scheduler.step(snap)
        self.assignments.extend(out)
        return out

    def _absorb_alive(self, step: int, alive: BoolArray) -> None:
        """Failures and rejoins: UAVs whose alive flag changed at `step`."""
        if self._all_alive and np.count_nonzero(alive) == alive.size:
            return
        for u in np.flatnonzero(self._was_alive & ~alive):
            self.failures.append((int(u), step))
        for u in np.flatnonzero(~self._was_alive & alive):
            self.rejoins.append((int(u), step))
        np.copyto(self._was_alive, alive)
        self._all_alive = np.count_nonzero(alive) == alive.size

    def _absorb_sightings(self, step: int, reports: StepReports) -> list[int]:
        """First detections of targets and threats by a live UAV; the new target ids."""
        alive = reports.alive
        new_ids: list[int] = []
        for t in reports.targets:
            if not alive[t.uav] or t.target_id in self.found:
                continue
            self.found[t.target_id] = step
            new_ids.append(t.target_id)
            self.detections.append(
                Detection(step=step, uav=t.uav, target_id=t.target_id, position_km=t.position_km)
            )
        for h in reports.threats:
            if alive[h.uav] and h.threat.id not in self.threats:
                self.threats[h.threat.id] = sensed_threat(
                    h.threat.id, h.threat.centre_km, h.threat.radius_km
                )
                self.threat_step[h.threat.id] = step
                self._known_threats = tuple(self.threats[k] for k in sorted(self.threats))
        if new_ids:
            self._found_ids = frozenset(self.found)
        return new_ids

    def _count_fallbacks(self, tiers: IntArray) -> None:
        """Add the live UAVs' constraint tiers of one step to `fallbacks`."""
        if not np.count_nonzero(tiers > 0):  # every constraint met (or no move)
            return
        # histogram of tiers 0..99 (100: no move); tier 3, say, is both a separation and a
        # not-viable fallback
        counts = np.bincount(np.where(tiers < 0, 100, tiers), minlength=101)
        if counts[1:100].any():
            for name, index in _FALLBACK_INDEX.items():
                self.fallbacks[name] += int(counts[index].sum())

    def goal_cells(self) -> IntArray:
        """(N, 2) the goal cell each UAV holds after the last step's assignments; -1 for none.

        What the ground station relays with the positions (`vehicles.knowledge.Snapshot`).
        """
        n = self.scenario.uavs.count
        if self.scheduler is None:
            return np.full((n, 2), -1, dtype=np.int64)
        return self.scheduler.goal_cells()

    def result(self, target_km: npt.NDArray[np.float64], wall_time_s: float) -> RunResult:
        """The run's record; `target_km` are the true tracks, for plots only."""
        s = self.scheduler
        return RunResult(
            scenario=self.scenario,
            planner=self.planner,
            seed=self.seed,
            curves=self.metrics.curves,
            found_step=dict(self.metrics.found_step),
            detections=list(self.detections),
            uav_cells=self.cells,
            uav_alive=self.alive,
            target_km=target_km,
            threat_known_step=dict(self.threat_step),
            assignments=list(self.assignments),
            releases=list(s.releases) if s else [],
            failures=list(self.failures),
            rejoins=list(self.rejoins),
            threat_violations=self.metrics.threat_violations,
            threat_violations_known=self.metrics.threat_violations_known,
            shared_cells=self.metrics.shared_cells,
            constraint_fallbacks=dict(self.fallbacks),
            cs_activated_step=s.activated_step if s else None,
            wall_time_s=wall_time_s,
        )


StepHook = Callable[[int, MissionLog, StepReports], None]
"""Called right after step k is recorded (`MissionLog.record_step`): the step, the log, the
reports (`gcs simulate --web`, `gcs replay`); the simulator reuses the reports' arrays in the
next step, so a hook copies what it keeps."""

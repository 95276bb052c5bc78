"""The record of one run, whatever drove it (simulator or ground station)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from gcs.cs import CLOUD_PLANNERS, Assignment
from gcs.cs.scheduler import CsEvent
from gcs.metrics import Curves
from protocol.states import Planner
from scenarios.load import scenario_hash
from scenarios.model import Scenario

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, kw_only=True)
class Detection:
    """A target seen for the first time."""

    step: int
    uav: int
    target_id: int
    position_km: tuple[float, float]


@dataclass
class RunResult:
    """Everything one run produced; `summary()` is the JSON of `gcs simulate`."""

    scenario: Scenario
    planner: Planner | None
    """The planner flown; None when the PettingZoo environment's agents steered (`gcs.env`)."""
    seed: int
    curves: Curves
    found_step: dict[int, int]
    detections: list[Detection]
    uav_cells: IntArray
    """(steps + 1, U, 2) cell of every UAV at every snapshot."""
    uav_alive: npt.NDArray[np.bool_]
    """(steps + 1, U) alive flags."""
    target_km: FloatArray
    """(steps + 1, T, 2) true target positions."""
    threat_known_step: dict[int, int]
    assignments: list[Assignment]
    releases: list[CsEvent]
    failures: list[tuple[int, int]]
    """(UAV index, iteration) of each failure."""
    threat_violations: int
    threat_violations_known: int
    shared_cells: int
    """Sum over iterations of the cells holding two or more live UAVs (C_c broken)."""
    constraint_fallbacks: dict[str, int]
    cs_activated_step: int | None
    wall_time_s: float = field(default=0.0)
    rejoins: list[tuple[int, int]] = field(default_factory=list)
    """(UAV index, iteration) of each UAV back in the mission after it was out."""

    def goal_cells(self) -> IntArray:
        """(steps + 1, U, 2) the goal cell each UAV held after each step, -1 for none.

        What the ground station relayed with the positions of that step: the
        releases the step reported are taken off, its new assignments put on.
        """
        n = self.scenario.uavs.count
        goals = np.full((self.scenario.steps + 1, n, 2), -1, dtype=np.int64)
        held: dict[int, tuple[int, int]] = {}
        releases = sorted(self.releases, key=lambda r: r.step)
        assignments = sorted(self.assignments, key=lambda a: a.step)
        r = a = 0
        for step in range(self.scenario.steps + 1):
            while r < len(releases) and releases[r].step == step:
                held.pop(releases[r].uav_id, None)
                r += 1
            while a < len(assignments) and assignments[a].step == step:
                held[assignments[a].uav_id] = assignments[a].centre_cell
                a += 1
            for u, cell in held.items():
                goals[step, u] = cell
        return goals

    @property
    def planner_name(self) -> str:
        """The planner's command-line name, or ``agents`` (`planner` None), as files carry it."""
        return "agents" if self.planner is None else self.planner.label

    def summary(self) -> dict[str, object]:
        """Deterministic JSON-ready summary (no wall time).

        "rejoins" is there only when a UAV came back into the mission after it
        was out (an outage, a vehicle re-admitted), so that every other run's
        summary is the bytes it always was.
        """
        s = self.scenario
        c = self.curves
        out: dict[str, object] = {
            "scenario": s.name,
            "scenario_hash": scenario_hash(s),
            "planner": self.planner_name,
            "seed": self.seed,
            "uavs": s.uavs.count,
            "steps": s.steps,
            "targets_total": len(s.targets),
            "targets_found": c.targets_found[-1],
            "targets_value": c.targets_value[-1],
            "coverage": c.coverage[-1],
            "coverage_with_threats": c.coverage_with_threats[-1],
            "threat_violations": self.threat_violations,
            "threat_violations_after_known": self.threat_violations_known,
            "shared_cells": self.shared_cells,
            "constraint_fallbacks": dict(self.constraint_fallbacks),
            "found_at_step": {str(t.id): self.found_step.get(t.id) for t in s.targets},
            "threat_known_at_step": {
                str(t.id): self.threat_known_step.get(t.id) for t in s.threats
            },
            "cs_activated_step": self.cs_activated_step,
            "assignments": [
                {
                    "step": a.step,
                    "uav": a.uav_id,
                    "subarea": a.subarea,
                    "centre_cell": list(a.centre_cell),
                }
                for a in self.assignments
            ],
            "releases": [
                {
                    "step": r.step,
                    "uav": r.uav_id,
                    "subarea": r.subarea,
                    "reason": r.state.name.lower(),
                    "cell": list(r.position_cell),
                }
                for r in self.releases
            ],
            "failures": [{"uav": u, "step": k} for u, k in self.failures],
            "curves": {
                "targets_found": c.targets_found,
                "coverage": [round(v, 6) for v in c.coverage],
                "coverage_with_threats": [round(v, 6) for v in c.coverage_with_threats],
                "threat_violations": c.threat_violations,
                "shared_cells": c.shared_cells,
                "alive": c.alive,
            },
        }
        if self.rejoins:
            out["rejoins"] = [{"uav": u, "step": k} for u, k in self.rejoins]
        return out


def human_summary(run: RunResult) -> str:
    """A few lines for a person: what `gcs simulate` and `gcs serve` print."""
    s = run.scenario
    c = run.curves
    lines = [
        f"scenario {s.name}  planner {run.planner_name}  seed {run.seed}  "
        f"uavs {s.uavs.count}  steps {s.steps}",
        f"targets found     {c.targets_found[-1]} / {len(s.targets)}",
        f"coverage          {100.0 * c.coverage[-1]:.1f} % sensed, "
        f"{100.0 * c.coverage_with_threats[-1]:.1f} % with known threats",
        f"threat violations {run.threat_violations} "
        f"({run.threat_violations_known} after the threat was known)",
        f"shared cells      {run.shared_cells} (two UAVs in one cell, summed over iterations)",
    ]
    if run.planner in CLOUD_PLANNERS:
        act = run.cs_activated_step
        lines.append(
            f"cloud server      active from step {act}, {len(run.assignments)} assignments"
            if act is not None
            else "cloud server      never activated (CS_ACT)"
        )
    if run.failures:
        lines.append("failures          " + ", ".join(f"UAV {u} at {k}" for u, k in run.failures))
    if run.rejoins:
        lines.append("back in           " + ", ".join(f"UAV {u} at {k}" for u, k in run.rejoins))
    return "\n".join(lines)

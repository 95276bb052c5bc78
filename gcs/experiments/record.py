"""The record of one finished run: what the store keeps and every output is made from.

It is small on purpose (final values, the four per-iteration curves, when each
target was found), so that thousands of runs fit in one JSON-lines file and a
record crosses a process or network boundary cheaply. Trajectories are not
kept: a run is deterministic for its seed, so Fig. 4 re-simulates the one run
it draws.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from gcs.result import RunResult
from protocol.states import Planner

RECORD_FORMAT = 2
"""Version of the JSON layout of a record (the `format` key of each line); 2 added both
coverage readings and the shared cells (a store of format 1 is refused, not misread)."""

CURVES = ("targets_found", "coverage", "coverage_with_threats", "threat_violations", "alive")
"""Per-iteration curves kept, index k = iteration 0..steps."""

PAPER_COVERAGE = "coverage_with_threats"
"""The coverage reading compared with the paper's numbers (docs/model.md, "Coverage"):
cells sensed or inside a threat known to the swarm. `coverage` is cells sensed only."""

FINALS = (
    "targets_found",
    "targets_value",
    "coverage",
    "coverage_with_threats",
    "shared_cells",
    "threat_violations",
    "threat_violations_after_known",
    "alive",
    "cs_activated_step",
    "assignments",
    "releases",
    "fallback_beyond_turn_limit",
    "fallback_separation",
    "fallback_not_viable",
    "fallback_stuck",
)
"""Final values kept; coverages are fractions in [0, 1], `cs_activated_step` may be None."""

Number = int | float


class RecordError(ValueError):
    """A stored line that is not a valid run record."""


@dataclass(frozen=True, kw_only=True)
class RunRecord:
    """Finals and curves of one run, with what identifies it."""

    run_id: str
    """Stable id (`gcs.experiments.grid.run_id`)."""
    planner: Planner
    """The planner flown."""
    seed: int
    """The run's seed."""
    scenario_name: str
    """Name of the resolved scenario."""
    scenario_hash: str
    """SHA-256 of the resolved scenario."""
    uavs: int
    """Number of UAVs."""
    steps: int
    """Iterations."""
    targets_total: int
    """Number of targets in the scenario."""
    finals: dict[str, Number | None]
    """Final values, keys `FINALS`."""
    found_at_step: dict[int, int | None]
    """Target id -> iteration it was first detected (None: never)."""
    failed_uavs: tuple[tuple[int, int], ...]
    """(UAV index, iteration) of every failure."""
    curves: dict[str, list[Number]]
    """Per-iteration curves, keys `CURVES`, each of length steps + 1."""
    wall_time_s: float
    """Time the simulation took on its worker (not part of any deterministic output)."""
    worker: str
    """`host:pid` of the worker that ran it."""
    package_version: str
    """Version of the package on the worker."""

    @property
    def missed_targets(self) -> list[int]:
        """Ids of the targets never found."""
        return sorted(t for t, k in self.found_at_step.items() if k is None)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict, one line of `runs.jsonl`."""
        return {
            "format": RECORD_FORMAT,
            "run_id": self.run_id,
            "planner": self.planner.label,
            "seed": self.seed,
            "scenario_name": self.scenario_name,
            "scenario_hash": self.scenario_hash,
            "uavs": self.uavs,
            "steps": self.steps,
            "targets_total": self.targets_total,
            "finals": dict(self.finals),
            "found_at_step": {str(k): v for k, v in sorted(self.found_at_step.items())},
            "failed_uavs": [list(f) for f in self.failed_uavs],
            "curves": {k: list(v) for k, v in self.curves.items()},
            "wall_time_s": self.wall_time_s,
            "worker": self.worker,
            "package_version": self.package_version,
        }

    @classmethod
    def from_json(cls, data: object) -> RunRecord:
        """Parse one stored line's object; raises RecordError if it is not a record."""
        if not isinstance(data, dict):
            raise RecordError("not a JSON object")
        if data.get("format") != RECORD_FORMAT:
            raise RecordError(f"unknown record format {data.get('format')!r}")
        try:
            record = cls(
                run_id=str(data["run_id"]),
                planner=Planner.parse(str(data["planner"])),
                seed=int(data["seed"]),
                scenario_name=str(data["scenario_name"]),
                scenario_hash=str(data["scenario_hash"]),
                uavs=int(data["uavs"]),
                steps=int(data["steps"]),
                targets_total=int(data["targets_total"]),
                finals={k: data["finals"][k] for k in FINALS},
                found_at_step={int(k): v for k, v in data["found_at_step"].items()},
                failed_uavs=tuple((int(u), int(k)) for u, k in data["failed_uavs"]),
                curves={k: list(data["curves"][k]) for k in CURVES},
                wall_time_s=float(data["wall_time_s"]),
                worker=str(data["worker"]),
                package_version=str(data["package_version"]),
            )
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise RecordError(f"missing or malformed field: {exc!r}") from None
        if any(len(v) != record.steps + 1 for v in record.curves.values()):
            raise RecordError("a curve does not have steps + 1 values")
        return record


def make_record(result: RunResult, *, run_id: str, worker: str, package_version: str) -> RunRecord:
    """The record of a finished simulation."""
    s = result.scenario
    summary = result.summary()  # deterministic, rounded curves: the same JSON as `gcs simulate`
    curves: Any = summary["curves"]
    fb = result.constraint_fallbacks
    finals: dict[str, Number | None] = {
        "targets_found": int(result.curves.targets_found[-1]),
        "targets_value": float(result.curves.targets_value[-1]),
        "coverage": float(result.curves.coverage[-1]),
        "coverage_with_threats": float(result.curves.coverage_with_threats[-1]),
        "shared_cells": int(result.shared_cells),
        "threat_violations": int(result.threat_violations),
        "threat_violations_after_known": int(result.threat_violations_known),
        "alive": int(result.curves.alive[-1]),
        "cs_activated_step": result.cs_activated_step,
        "assignments": len(result.assignments),
        "releases": len(result.releases),
        "fallback_beyond_turn_limit": int(fb.get("beyond_turn_limit", 0)),
        "fallback_separation": int(fb.get("separation", 0)),
        "fallback_not_viable": int(fb.get("not_viable", 0)),
        "fallback_stuck": int(fb.get("stuck", 0)),
    }
    if result.planner is None:
        raise ValueError("make_record: a run of the environment's agents has no planner to record")
    return RunRecord(
        run_id=run_id,
        planner=result.planner,
        seed=result.seed,
        scenario_name=s.name,
        scenario_hash=str(summary["scenario_hash"]),
        uavs=s.uavs.count,
        steps=s.steps,
        targets_total=len(s.targets),
        finals=finals,
        found_at_step={t.id: result.found_step.get(t.id) for t in s.targets},
        failed_uavs=tuple(result.failures),
        curves={k: list(curves[k]) for k in CURVES},
        wall_time_s=float(result.wall_time_s),
        worker=worker,
        package_version=package_version,
    )

"""The snapshots a recorded run relayed, rebuilt from its record (for the alone-vs-batch tests)."""

from __future__ import annotations

import numpy as np

from gcs.result import RunResult
from vehicles.airframe import DIRECTIONS
from vehicles.knowledge import Snapshot


def headings_at(cells: np.ndarray, step: int) -> np.ndarray:
    """(N,) each UAV's heading after the move into `step` (north at step 0 or without a move)."""
    out = np.full(cells.shape[1], 2, dtype=np.int64)
    if step == 0:
        return out
    for u, dv in enumerate(cells[step] - cells[step - 1]):
        match = np.flatnonzero((dv == DIRECTIONS).all(axis=1))
        out[u] = match[0] if match.size else 2
    return out


def run_snapshot(run: RunResult, step: int, goals: np.ndarray) -> Snapshot:
    """The snapshot of `step` as the ground station relayed it; `goals` is `run.goal_cells()`."""
    s = run.scenario
    return Snapshot(
        step=step,
        cells=run.uav_cells[step],
        headings=headings_at(run.uav_cells, step),
        alive=run.uav_alive[step],
        goal_cells=goals[step],
        found=tuple(t for t, st in run.found_step.items() if st == step),
        threats=tuple(
            s.threats[tid - 1] for tid, st in run.threat_known_step.items() if st == step
        ),
    )

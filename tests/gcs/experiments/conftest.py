"""Small grids for the experiment tests: a few short runs, so the whole folder takes seconds."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from gcs.experiments import GridSpec, RunStore, expand_grid, run_grid
from gcs.experiments.executors import Executor
from gcs.experiments.outputs import write_outputs
from gcs.experiments.results import collect
from protocol.states import Planner

STEPS = 30
"""Iterations per test run (the paper: 250)."""


@pytest.fixture
def small_spec() -> GridSpec:
    """Two planners, 10 UAVs, 3 seeds, 30 iterations."""
    return GridSpec(
        planners=(Planner.IAPF, Planner.HL_APF), uavs=(10,), runs=3, steps=STEPS, base_seed=5
    )


def run_into(spec: GridSpec, out: Path, executor: Executor) -> bytes:
    """Run `spec` into `out` and return the bytes of finals.csv."""
    grid = expand_grid(spec)
    with RunStore(out) as store:
        outcome = run_grid(grid.runs(), store, executor)
        assert not outcome.failures, outcome.failures[0].error
        write_outputs(collect(grid, store), out, spec, {"command": "test"})
    return (out / "finals.csv").read_bytes()


@pytest.fixture
def run_small() -> Callable[[GridSpec, Path, Executor], bytes]:
    """`run_into` as a fixture."""
    return run_into

"""The one function every executor calls: run one run, return its record.

It is a top-level function of plain, picklable data so that the serial path,
the process pool and a Dask cluster all run exactly the same code. The task
carries the resolved scenario itself (a few KB), not a file name, so a remote
worker needs no scenario files; the worker recomputes the scenario hash and
checks the package version, so a worker running different code refuses the
run instead of storing a result that does not belong to the run id.
"""

from __future__ import annotations

import os
import socket
from dataclasses import dataclass

from gcs.experiments.grid import RunSpec, package_version
from gcs.experiments.record import RunRecord, make_record
from gcs.sim import simulate
from protocol.states import Planner
from scenarios import Scenario, scenario_hash


class WorkerMismatchError(RuntimeError):
    """The worker's package or scenario model differs from the client's."""


@dataclass(frozen=True, kw_only=True)
class RunTask:
    """Everything a worker needs for one run."""

    run_id: str
    """Stable id of the run."""
    planner: Planner
    """The planner to fly."""
    seed: int
    """The run's seed."""
    scenario: Scenario
    """The resolved scenario."""
    scenario_hash: str
    """Its hash as computed by the client."""
    package_version: str
    """The client's package version."""

    @classmethod
    def of(cls, run: RunSpec) -> RunTask:
        """The task of a run of a grid."""
        s = run.setting
        return cls(
            run_id=run.run_id,
            planner=s.planner,
            seed=run.seed,
            scenario=s.scenario,
            scenario_hash=s.scenario_hash,
            package_version=package_version(),
        )


def run_one(task: RunTask) -> RunRecord:
    """Simulate one run and return its record (raises WorkerMismatchError on a foreign worker)."""
    mine = package_version()
    if mine != task.package_version:
        raise WorkerMismatchError(
            f"worker {socket.gethostname()} has hlapf-gcs {mine}, the client {task.package_version}"
        )
    if scenario_hash(task.scenario) != task.scenario_hash:
        raise WorkerMismatchError(
            f"worker {socket.gethostname()} resolves the scenario to a different hash: "
            "install the same version of hlapf-gcs on every worker"
        )
    result = simulate(task.scenario, task.planner, task.seed)
    return make_record(
        result,
        run_id=task.run_id,
        worker=f"{socket.gethostname()}:{os.getpid()}",
        package_version=mine,
    )

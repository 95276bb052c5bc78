"""Shared for the live map's tests: a recorded mission; `webhelp.py` beside this file and the
fake vehicles of tests/gcs/server (`serve_fakes.py`) importable.

The suite runs with `--import-mode=importlib`, which puts no test directory on
`sys.path`; both are plain test code.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from gcs.result import RunResult
from gcs.sim import simulate
from gcs.web.replay import Recorder
from protocol.states import Planner
from scenarios import load_scenario

for _folder in (Path(__file__).resolve().parent, Path(__file__).resolve().parents[1] / "server"):
    if str(_folder) not in sys.path:
        sys.path.insert(0, str(_folder))


@pytest.fixture(scope="session")
def recorded() -> tuple[Recorder, RunResult]:
    """3 UAVs, 40 steps of the paper's mission, every step's view recorded."""
    scenario = load_scenario("paper", uavs=3, steps=40, overrides=["cs.use_activation=false"])
    recorder = Recorder()
    return recorder, simulate(scenario, Planner.HL_APF, 2, on_step=recorder.on_step)

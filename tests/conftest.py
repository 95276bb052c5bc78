"""Shared fixtures: the paper scenario, loaded once per session; `wirefuzz` importable.

Hypothesis runs under the profile named by HYPOTHESIS_PROFILE: `scripts/test` (so CI)
uses "ci", derandomized, so that a run of the suite is fixed by its commit; the default
profile draws new examples each run, for exploring.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from hypothesis import settings

from scenarios import Scenario, load_scenario

settings.register_profile("ci", derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:  # --import-mode=importlib puts no test directory there
    sys.path.insert(0, _HERE)


@pytest.fixture(scope="session")
def paper() -> Scenario:
    """The paper's mission exactly as shipped."""
    return load_scenario("paper")

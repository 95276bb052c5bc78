"""Shared fixtures: the paper scenario, loaded once per session; `wirefuzz` importable."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from scenarios import Scenario, load_scenario

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:  # --import-mode=importlib puts no test directory there
    sys.path.insert(0, _HERE)


@pytest.fixture(scope="session")
def paper() -> Scenario:
    """The paper's mission exactly as shipped."""
    return load_scenario("paper")

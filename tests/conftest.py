"""Shared fixtures: the paper scenario, loaded once per session; `wirefuzz` importable.

Hypothesis runs under the profile named by HYPOTHESIS_PROFILE: `scripts/test` (so CI)
uses "ci", derandomized, so that a run of the suite is fixed by its commit; the default
profile draws new examples each run, for exploring.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pytest
from hypothesis import settings

from scenarios import Scenario, load_scenario

settings.register_profile("ci", derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

# The tests send stop signals to the processes they start, as a terminal or a supervisor
# would. A suite started in the background (`nohup`, `&` in a script) ignores SIGHUP or
# SIGINT, its children would inherit that, and they rightly keep ignoring an ignored signal
# (protocol.processes): so the suite starts its children as a terminal would.
for _signum, _default in (
    (signal.SIGHUP, signal.SIG_DFL),
    (signal.SIGINT, signal.default_int_handler),
):
    if signal.getsignal(_signum) is signal.SIG_IGN:
        signal.signal(_signum, _default)

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:  # --import-mode=importlib puts no test directory there
    sys.path.insert(0, _HERE)


@pytest.fixture(scope="session")
def paper() -> Scenario:
    """The paper's mission exactly as shipped."""
    return load_scenario("paper")

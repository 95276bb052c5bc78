"""examples/iapf_env.py: the IAPF flown through the PettingZoo environment prints the
summary `gcs simulate --planner iapf --json` prints, byte for byte."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.sim import simulate
from protocol.states import Planner
from scenarios import load_scenario

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "iapf_env.py"


def run_example(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, str(EXAMPLE), *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )


@pytest.mark.parametrize("seed", [3, 17])
def test_the_env_driven_iapf_equals_gcs_simulate(seed: int) -> None:
    done = run_example("--seed", str(seed))
    assert done.returncode == 0, done.stderr
    want = json.dumps(
        simulate(load_scenario("paper"), Planner.IAPF, seed).summary(), sort_keys=True
    )
    assert done.stdout == want + "\n"
    assert "summed reward" in done.stderr


def test_best_moves_only_and_a_bad_option() -> None:
    done = run_example("--seed", "1", "--steps", "40", "--action-type", "move")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["steps"] == 40
    bad = run_example("--set", "uavs.count=0")
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "uavs.count" in bad.stderr

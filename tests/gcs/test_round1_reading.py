"""Release 0.1's reading of the paper stays available, bit for bit.

tests/data/round1-golden.json holds 14 runs recorded with hlapf-gcs 0.1 (git
d75b5cf): three planners, 10 and 20 UAVs, a failure schedule; each with its
whole summary (curves included) and a hash of every UAV's cell at every step.
The `paper-0.1` scenario (straight-line targets, spent priors, eq. (10) on the
9-cell stencil, C_c against the positions before the move) must reproduce
every one of them through today's compiled step.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs.sim import simulate
from protocol.states import Planner
from scenarios import load_scenario
from scenarios.model import Failure

GOLDEN = json.loads((Path(__file__).parents[1] / "data" / "round1-golden.json").read_text())
ROUND1_SETS = [
    "target_motion.heading_model=fixed",
    "iapf.prior_expiry=searched",
    "iapf.urp_stencil=field",
    "uavs.separation_rule=snapshot",
]
"""The four `--set`s that turn today's `paper` into release 0.1's reading (paper-0.1.yaml)."""


def _same(run: dict, summary: dict, cells: np.ndarray) -> list[str]:  # type: ignore[type-arg]
    """The keys of the recorded summary that differ (today's summary has more keys)."""
    want = run["summary"]
    diffs = [k for k, v in want.items() if k != "curves" and summary.get(k) != v]
    diffs += [f"curves.{k}" for k, v in want["curves"].items() if summary["curves"].get(k) != v]
    sha = hashlib.sha256(np.ascontiguousarray(cells, dtype=np.int64).tobytes()).hexdigest()
    if sha != run["uav_cells_sha256"]:
        diffs.append("uav_cells")
    return diffs


@pytest.mark.parametrize(
    "run", GOLDEN["runs"], ids=lambda r: f"{r['planner']}-s{r['seed']}-u{r['uavs']}"
)
def test_the_release_0_1_reading_reproduces_its_runs(run: dict) -> None:  # type: ignore[type-arg]
    s = load_scenario("paper-0.1", uavs=run["uavs"])
    if run["failures"]:
        s = dataclasses.replace(
            s, failures=tuple(Failure(count=c, step=k) for c, k in run["failures"])
        )
    result = simulate(s, Planner.parse(run["planner"]), run["seed"])
    assert _same(run, result.summary(), result.uav_cells) == []


def test_the_four_sets_on_the_command_line_give_the_same_runs() -> None:
    """`gcs simulate --set ...` (the issue's words) equals the recorded HL-APF run."""
    run = next(r for r in GOLDEN["runs"] if r["planner"] == "hl-apf" and r["uavs"] == 10)
    sets = [a for s in ROUND1_SETS for a in ("--set", s)]
    command = [sys.executable, "-m", "gcs", "simulate", "--planner", "hl-apf"]
    out = subprocess.run(
        [*command, "--seed", str(run["seed"]), *sets, "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    summary = json.loads(out.stdout)
    want = run["summary"]
    assert {k: summary[k] for k in want if k != "curves"} == {
        k: v for k, v in want.items() if k != "curves"
    }
    assert all(summary["curves"][k] == v for k, v in want["curves"].items())


def test_todays_reading_differs() -> None:
    """And the default is not release 0.1's (the golden runs would then test nothing new)."""
    run = GOLDEN["runs"][4]
    result = simulate(load_scenario("paper"), Planner.parse(run["planner"]), run["seed"])
    assert _same(run, result.summary(), result.uav_cells) != []

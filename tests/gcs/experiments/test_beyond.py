"""Beyond the paper: the grids of our experiments and how a comparison is judged."""

from __future__ import annotations

import pytest

from gcs.experiments.beyond import Comparison
from gcs.experiments.paper import EXPERIMENT_RUNS, OURS, paper_experiments, paper_grids, shortfall
from gcs.experiments.stats import Describe
from protocol.states import Planner


def test_our_grids_fly_every_planner_on_the_paper_and_the_unseen_layouts() -> None:
    specs = paper_grids()
    beyond = specs["beyond"]
    assert beyond.planners == (Planner.HORIZON, Planner.HL_APF, Planner.HAPF_ACO, Planner.IAPF)
    assert beyond.uavs == (10, 20) and beyond.failures == ((), ((4, 100),))
    assert beyond.scenario == "paper" and beyond.runs == 100
    for name in ("unseen-1", "unseen-2"):
        assert specs[name].scenario == name and specs[name].planners == beyond.planners
        assert specs[name].uavs == (10,) and EXPERIMENT_RUNS[name] == 100
    assert OURS == ("beyond", "unseen-1", "unseen-2")
    short = paper_grids(steps=50, scenario="paper")
    assert short["beyond"].failures == ((), ((4, 20),))  # scaled as Fig. 9's
    assert paper_grids(scenario="paper-20")["unseen-1"].scenario == "unseen-1"


def test_a_full_reproduction_includes_ours() -> None:
    grids = paper_experiments()
    assert shortfall(grids) == []
    del grids["unseen-2"]
    assert shortfall(grids) == ["no unseen-2"]


@pytest.mark.parametrize(
    ("low", "high", "verdict"),
    [(0.1, 0.5, "wins"), (-0.1, 0.5, "tie"), (-0.5, -0.1, "loses"), (None, None, "tie")],
)
def test_a_win_is_an_interval_above_zero(
    low: float | None, high: float | None, verdict: str
) -> None:
    d = Describe(n=100, mean=0.2, std=1.0, ci_low=low, ci_high=high)
    c = Comparison(experiment="beyond", left=None, right=None, metric="targets_found", difference=d)  # type: ignore[arg-type]
    assert c.verdict == verdict

"""Grid expansion: run ids stable and distinct, the same seeds for every planner, validation."""

from __future__ import annotations

import pytest

from gcs.experiments import GridError, GridSpec, OverrideSet, expand_grid
from gcs.experiments.grid import parse_planners, unique_runs
from protocol.states import Planner
from scenarios import ScenarioError


def test_every_setting_runs_the_same_seeds_and_ids_are_distinct(small_spec: GridSpec) -> None:
    grid = expand_grid(small_spec)
    runs = grid.runs()
    assert [s.key for s in grid.settings] == ["iapf-u10-default-none", "hl-apf-u10-default-none"]
    assert grid.seeds == (5, 6, 7)
    seeds_by_planner = {
        p: [r.seed for r in runs if r.setting.planner == p] for p in (Planner.IAPF, Planner.HL_APF)
    }
    assert seeds_by_planner[Planner.IAPF] == seeds_by_planner[Planner.HL_APF] == [5, 6, 7]
    ids = [r.run_id for r in runs]
    assert len(set(ids)) == len(ids) == 6
    assert all(len(i) == 16 and int(i, 16) >= 0 for i in ids)


def test_run_ids_are_stable_across_expansions(small_spec: GridSpec) -> None:
    a = [r.run_id for r in expand_grid(small_spec).runs()]
    b = [r.run_id for r in expand_grid(small_spec).runs()]
    assert a == b
    more = GridSpec(**{**small_spec.__dict__, "runs": 5})
    c = [r.run_id for r in expand_grid(more).runs()]
    assert set(a) <= set(c), "adding seeds keeps the ids of the existing runs"


def test_same_resolved_setting_shares_run_ids() -> None:
    """Table 4 set 1 spells out the defaults: its runs are the default HL-APF runs."""
    spec = GridSpec(
        planners=(Planner.HL_APF,),
        uavs=(10,),
        runs=2,
        steps=30,
        sets=(
            OverrideSet(name="default"),
            OverrideSet(name="set1", overrides=("cs.use_activation=true", "cs.use_cooldown=true")),
            OverrideSet(name="set2", overrides=("cs.use_activation=false",)),
        ),
    )
    grid = expand_grid(spec)
    d, s1, s2 = grid.settings
    assert [d.run_id(k) for k in grid.seeds] == [s1.run_id(k) for k in grid.seeds]
    assert d.run_id(0) != s2.run_id(0)
    assert len(unique_runs(grid.runs())) == 4


def test_failure_axis_and_uav_counts() -> None:
    spec = GridSpec(
        planners=(Planner.HL_APF,), uavs=(10, 15), runs=1, steps=30, failures=((), ((4, 10),))
    )
    keys = [s.key for s in expand_grid(spec).settings]
    assert keys == [
        "hl-apf-u10-default-none",
        "hl-apf-u10-default-4@10",
        "hl-apf-u15-default-none",
        "hl-apf-u15-default-4@10",
    ]
    assert expand_grid(spec).settings[1].scenario.failures[0].count == 4


@pytest.mark.parametrize(
    ("changes", "field", "text"),
    [
        ({"planners": (Planner.IAPF, Planner.IAPF)}, "planners", "listed twice"),
        ({"uavs": (0,)}, "uavs", "must be >= 1"),
        ({"runs": 0}, "runs", "must be >= 1"),
        ({"runs": 100_001}, "runs", "must be <= 100000"),
        ({"base_seed": -1}, "seed", "must be >= 0"),
        ({"base_seed": 2**64 - 1, "runs": 2}, "seed", f"last seed {2**64} exceeds"),
        ({"sets": (OverrideSet(name="a b"),)}, "sets", "bad set name"),
        ({"sets": (OverrideSet(name="x", overrides=("cs.nope=1",)),)}, "sets", "x: cs.nope"),
        ({"failures": (((40, 10),),)}, "failures", "40@10"),
    ],
)
def test_bad_grids_name_the_axis(changes: dict[str, object], field: str, text: str) -> None:
    base = {"planners": (Planner.IAPF,), "uavs": (10,), "runs": 1, "steps": 30}
    with pytest.raises(GridError) as info:
        expand_grid(GridSpec(**{**base, **changes}))  # type: ignore[arg-type]
    assert info.value.field == field
    assert text in str(info.value)


def test_planner_names_are_read_once_an_unknown_one_named() -> None:
    assert parse_planners(["horizon", "iapf"]) == (Planner.HORIZON, Planner.IAPF)
    with pytest.raises(GridError, match="unknown planner 'astar'") as info:
        parse_planners(["iapf", "astar"])
    assert info.value.field == "planners"


def test_a_bad_common_override_is_a_scenario_error() -> None:
    with pytest.raises(ScenarioError, match=r"iapf\.k_atx"):
        expand_grid(GridSpec(planners=(Planner.IAPF,), runs=1, overrides=("iapf.k_atx=1",)))

"""gcs.web.frames: what the page shows of each step is the mission's record, step by step."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest

from gcs.cs.partition import make_partition
from gcs.result import RunResult
from gcs.sim import simulate
from gcs.web.frames import UAV_STATES, geo_lattice, mission_record, partition_record
from gcs.web.history import MissionHistory
from gcs.web.replay import Recorder, history_from_simulation
from protocol.geo import scenario_geo
from protocol.states import Planner
from scenarios import load_scenario


@pytest.fixture(scope="module")
def flown() -> tuple[Recorder, RunResult]:
    """The paper's mission with 6 UAVs for 120 steps, the cloud server active from the start,
    and a failure at step 40."""
    scenario = load_scenario(
        "paper", uavs=6, steps=120, failures=[(1, 40)], overrides=["cs.use_activation=false"]
    )
    recorder = Recorder()
    result = simulate(scenario, Planner.HL_APF, 3, on_step=recorder.on_step)
    return recorder, result


def test_every_step_is_the_runs_record(flown: tuple[Recorder, RunResult]) -> None:
    recorder, result = flown
    c = result.curves
    assert [v.step for v in recorder.views] == list(range(121))
    for k, view in enumerate(recorder.views):
        r = view.record
        assert r["targets_found"] == c.targets_found[k]
        assert r["coverage"] == round(c.coverage[k], 6)
        assert r["coverage_with_threats"] == round(c.coverage_with_threats[k], 6)
        assert r["alive"] == c.alive[k]
        cells = [u["cell"] for u in r["uavs"]]
        assert cells == result.uav_cells[k].tolist()
        assert [u["alive"] for u in r["uavs"]] == result.uav_alive[k].tolist()
        json.dumps(r, allow_nan=False)  # JSON as sent, no NaN or infinity


def test_events_appear_once_at_their_step(flown: tuple[Recorder, RunResult]) -> None:
    recorder, result = flown
    shown = [(d["step"], d["target_id"]) for v in recorder.views for d in v.record["detections"]]
    assert shown == [(d.step, d.target_id) for d in result.detections]
    assigned = [
        (v.step, a["uav"], a["subarea"]) for v in recorder.views for a in v.record["assignments"]
    ]
    assert assigned == [(a.step, a.uav_id, a.subarea) for a in result.assignments]
    assert assigned, "the cloud server assigned nobody: the scenario does not exercise it"
    released = [(v.step, r["uav"]) for v in recorder.views for r in v.record["releases"]]
    assert released == [(r.step, r.uav_id) for r in result.releases]
    learnt = {t["id"]: v.step for v in recorder.views for t in v.record["threats"]}
    assert learnt == result.threat_known_step
    last = recorder.views[-1].record
    assert last["assignments_total"] == len(result.assignments)
    assert last["cs_activated_step"] == result.cs_activated_step


def test_states_say_who_is_assigned_released_and_out(flown: tuple[Recorder, RunResult]) -> None:
    recorder, result = flown
    failed_uav, failed_step = result.failures[0]
    seen = set()
    for view in recorder.views:
        for u in view.record["uavs"]:
            assert u["state"] in UAV_STATES
            seen.add(u["state"])
            if u["uav"] == failed_uav:
                assert (u["state"] == "failed") == (view.step >= failed_step)
            if u["subarea"] >= 0:
                assert u["goal_km"] is not None
    assert {"iapf", "assigned", "released", "failed"} <= seen


def test_the_heat_layer_is_algorithm_1s_search_map(flown: tuple[Recorder, RunResult]) -> None:
    recorder, _ = flown
    scenario = recorder.log.scenario
    a = scenario.area
    final = recorder.log.scheduler.search_map.values
    layer = np.frombuffer(recorder.views[-1].layer, dtype=np.uint8).reshape(a.cells_y, a.cells_x)
    assert np.array_equal(layer.T, np.rint(final * 255).astype(np.uint8))
    assert np.frombuffer(recorder.views[0].layer, dtype=np.uint8).any()  # step 0 stamps discs


def test_sub_areas_hold_eq_12_and_13_and_the_holders(flown: tuple[Recorder, RunResult]) -> None:
    recorder, _ = flown
    active = [v for v in recorder.views if v.record["cs_active"]]
    assert active
    for view in recorder.views:
        sub = view.subareas
        assert sub is not None
        held = {int(u): k for k, u in enumerate(sub.held_by) if u >= 0}
        for u in view.record["uavs"]:
            assert held.get(u["uav"], -1) == u["subarea"]
        if view.record["cs_active"] and np.isfinite(sub.priority).any():
            best = int(np.argmin(sub.priority))
            assert sub.held_by[best] < 0  # a held sub-area is never the next pick
        for k in np.flatnonzero(sub.cooling_by >= 0):
            u = int(sub.cooling_by[k])
            row = view.record["uavs"][u]
            assert row["cooldown_until"] is not None and view.step <= row["cooldown_until"]
        json.dumps(sub.to_json(), allow_nan=False)


@pytest.mark.parametrize("planner", [Planner.IAPF, Planner.HORIZON])
def test_without_hl_apfs_sub_areas_the_layer_is_the_searched_grid(planner: Planner) -> None:
    # IAPF has no cloud server; the horizon planner's matching has no sub-areas to draw
    scenario = load_scenario("paper", uavs=3, steps=16)
    recorder = Recorder()
    result = simulate(scenario, planner, 1, on_step=recorder.on_step)
    history = history_from_simulation(recorder, result)
    if planner == Planner.IAPF:
        assert history.partition is None and history.mission["cloud_server"] is False
    view = recorder.views[-1]
    assert view.subareas is None
    searched = np.frombuffer(view.layer, dtype=np.uint8) > 0
    assert searched.mean() == pytest.approx(result.curves.coverage[-1])


def test_mission_record_geo_and_partition() -> None:
    scenario = load_scenario("paper", uavs=4, steps=10)
    keys = [11, 12, 267, 268]  # two networks of two, from system id 11
    m = mission_record(scenario, Planner.HL_APF, 7, kind="live", keys=keys, mission_id=5)
    assert m["uav_count"] == 4 and m["keys"] == keys and m["kind"] == "live"
    assert m["vehicle_names"][1:3] == ["system id 12", "system id 11 of network 1"]
    assert mission_record(scenario, Planner.IAPF, 7, kind="simulate")["keys"] == [1, 2, 3, 4]
    with pytest.raises(ValueError, match="3 vehicle keys for 4 UAVs"):
        mission_record(scenario, Planner.IAPF, 7, kind="simulate", keys=[1, 2, 3])
    assert len(m["threats"]) == len(scenario.threats)
    geo = scenario_geo(scenario)
    lattice = geo_lattice(scenario)
    assert lattice["x_km"][0] == 0 and lattice["x_km"][-1] == scenario.area.size_km_x
    j, i = 3, 4
    x, y = lattice["x_km"][i], lattice["y_km"][j]
    assert lattice["lat_lon_deg"][j][i] == list(geo.km_to_latlon(x, y))
    p = partition_record(scenario, Planner.HL_APF)
    assert p is not None
    part = make_partition(scenario.area, scenario.cs.partitions)
    assert p["n"] == part.n and len(p["centres_km"]) == part.count
    assert partition_record(scenario, Planner.IAPF) is None
    MissionHistory(m, partition=p).mission_message()  # encodes


def test_a_heavy_part_is_base64_of_the_layer(flown: tuple[Recorder, RunResult]) -> None:
    recorder, result = flown
    history = history_from_simulation(recorder, result)
    heavy = json.loads(history.heavy(50))
    assert base64.b64decode(heavy["layer"]) == recorder.views[50].layer
    assert heavy["subareas"]["held_by"] == recorder.views[50].subareas.held_by.tolist()

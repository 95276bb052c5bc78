"""Loading, overrides and validation of scenarios."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

import pytest

from scenarios import Scenario, ScenarioError, available_scenarios, load_scenario, scenario_hash
from scenarios.load import scenario_to_dict
from scenarios.schema import start_cell_table, start_cells


def test_paper_encodes_section_3_1_and_tables(paper: Scenario) -> None:
    assert (paper.area.cells_x, paper.area.cells_y) == (100, 100)
    assert paper.area.cell_km_x == 1.0 and paper.dt_s == 10.0 and paper.steps == 250
    assert paper.uavs.count == 10 and paper.uavs.sensor_radius_km == 3.0
    assert paper.uavs.max_turn_deg == 45.0 and paper.uavs.speed_m_s == 100.0
    assert len(paper.targets) == 20 and len(paper.threats) == 5
    assert [t.id for t in paper.prior_targets] == list(range(1, 13))
    t9 = paper.targets[8]
    assert t9.start_km == (8.0, 15.0) and t9.speed_m_s == 10 and t9.heading_rad == 1.0
    assert paper.targets[4].speed_m_s == 30 and paper.targets[4].heading_rad is None
    assert paper.targets[0].speed_m_s is None and paper.targets[0].known == {"position"}
    assert paper.threats[2].centre_km == (60.0, 30.0) and paper.threats[2].radius_km == 6.0
    ip, cs = paper.iapf, paper.cs
    assert (ip.k_srp, ip.beta, ip.k_trp, ip.d_max_km) == (3.0, 0.9, 20.0, 3.0)  # Table 3
    assert (cs.s_map_infimum, cs.tau, cs.gamma) == (0.1, 0.9, 0.2)  # Table 3
    assert (cs.w_p0, cs.w_p1, cs.w_p2) == (10.0, 0.1, 1.0)  # Table 3
    assert math.isclose(paper.l_max_km, 250 / 12 + 6)  # eq. (6)
    assert paper.n_srp == 10  # eq. (7): sqrt((100 + 100) / 2)


def test_shipped_scenarios_and_uav_count_variants() -> None:
    assert {"paper", "paper-15", "paper-20"} <= set(available_scenarios())
    assert load_scenario("paper-15").uavs.count == 15
    s20 = load_scenario("paper-20")
    assert s20.uavs.count == 20 and s20.name == "paper-20"
    assert load_scenario("paper", uavs=20).uavs == s20.uavs


def test_start_cells_evenly_spaced_on_south_edge(paper: Scenario) -> None:
    assert start_cells(paper) == [(5 + 10 * i, 0) for i in range(10)]


def test_override_by_dotted_path() -> None:
    s = load_scenario("paper", overrides=["iapf.k_att=8", "targets[3].value=2.5"])
    assert s.iapf.k_att == 8.0 and s.targets[3].value == 2.5


def test_hash_changes_with_any_value(paper: Scenario) -> None:
    assert scenario_hash(paper) == scenario_hash(load_scenario("paper"))
    assert scenario_hash(paper) != scenario_hash(load_scenario("paper", overrides=["cs.tau=0.8"]))


def _hash_of_text(s: Scenario) -> str:
    text = json.dumps(scenario_to_dict(s), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def test_the_remembered_hash_is_the_hash_of_the_text(paper: Scenario) -> None:
    # equal scenarios whose JSON differs (250.0 steps, a 10 s step as an int) keep their own
    as_float = dataclasses.replace(paper, steps=float(paper.steps))
    as_int = dataclasses.replace(paper, dt_s=int(paper.dt_s))
    for s in (paper, as_float, load_scenario("paper"), paper, as_float, as_int, as_int):
        assert scenario_hash(s) == _hash_of_text(s)
    assert as_float == paper == as_int
    assert len({scenario_hash(paper), scenario_hash(as_float), scenario_hash(as_int)}) == 3


def test_a_file_loaded_again_is_read_again_and_validated_once(tmp_path: Path) -> None:
    path = tmp_path / "mine.yaml"
    path.write_text("extends: paper\nsteps: 40\n", encoding="utf-8")
    first = load_scenario(str(path))
    assert load_scenario(str(path)) is first  # the same text and options: the same scenario
    assert load_scenario(str(path), uavs=4).uavs.count == 4
    assert load_scenario(str(path)).uavs.count == first.uavs.count  # the override did not stick
    path.write_text("extends: paper\nsteps: 41\n", encoding="utf-8")
    assert load_scenario(str(path)).steps == 41  # an edited file is parsed again
    path.write_text("extends: paper\nsteps: -1\n", encoding="utf-8")
    for _ in range(2):  # a failure is never remembered
        with pytest.raises(ScenarioError, match="steps"):
            load_scenario(str(path))
    path.write_text("extends: paper\nsteps: 40\n", encoding="utf-8")
    assert load_scenario(str(path)) is first


def test_the_remembered_parse_is_a_copy() -> None:
    a = load_scenario("paper", overrides=["targets[3].value=7"])
    b = load_scenario("paper")
    assert a.targets[3].value == 7 and b.targets[3].value != 7
    assert b == load_scenario("paper", overrides=[]) and b is load_scenario("paper")


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("targets[3].speed_m_s=-5", "targets[3].speed_m_s: must be >= 0, got -5"),
        ("iapf.k_atx=3", "iapf.k_atx: unknown key"),
        ("iapf.x.y=3", "--set iapf.x.y: iapf has no key 'x'"),
        ("cs.tau=1.5", "cs.tau: must be in [0, 1], got 1.5"),
        ("uavs.count=abc", "uavs.count: must be an integer, got 'abc'"),
        ("targets[40].value=1", "--set targets[40].value: targets has no item [40]"),
        ("cs.part_value=median", "cs.part_value: must be 'mean' or 'sum', got 'median'"),
        ("uavs.speed_m_s=50", "uavs.speed_m_s: speed_m_s * dt_s must be one square cell"),
        ("steps", "--set: expected PATH=VALUE, got 'steps'"),
    ],
)
def test_bad_overrides_name_the_path_and_rule(override: str, message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario("paper", overrides=[override])
    assert str(err.value).startswith(message)


def write(tmp_path: Path, text: str) -> str:
    p = tmp_path / "s.yaml"
    p.write_text(text, encoding="utf-8")
    return str(p)


def test_file_extending_paper(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, "extends: paper\nname: mine\ncs:\n  partitions: 4\n"))
    assert s.name == "mine" and s.cs.partitions == 4 and s.cs.tau == 0.9


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("extends: paper\nbogus: 1\n", "bogus: unknown key"),
        ("extends: paper\ncs:\n  nope: 1\n", "cs.nope: unknown key"),
        ("extends: paper\nuavs:\n  start_cells: [[0, 0]]\n", "uavs.start_cells: must list 10"),
        (
            "extends: paper\nthreats:\n  - {id: 1, centre_km: [5, 0], radius_km: 3}\n",
            "uavs.start_edge: UAV 0 would start inside threat 1",
        ),
        (
            "extends: paper\ntargets:\n  - {id: 1, start_km: [1, 1], speed_m_s: random, "
            "heading_rad: 0, known: [position, speed]}\n",
            "targets[0].known: lists speed, which is random",
        ),
        ("name: [unclosed\n", "not valid YAML"),
        ("- a\n- b\n", "must be a YAML mapping"),
        (
            "extends: paper\norigin:\n  lat_deg: 91\n  lon_deg: 0\n  alt_m: 0\n",
            "origin.lat_deg: must be in [-90, 90], got 91",
        ),
    ],
)
def test_bad_files(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=None) as err:
        load_scenario(write(tmp_path, text))
    assert message in str(err.value)


def test_missing_key_is_an_error(tmp_path: Path) -> None:
    text = (Path(__file__).parents[2] / "scenarios" / "data" / "paper.yaml").read_text()
    text = text.replace("dt_s: 10.0", "")
    with pytest.raises(ScenarioError, match="dt_s: is required"):
        load_scenario(write(tmp_path, text))


def test_unknown_scenario_name() -> None:
    with pytest.raises(ScenarioError, match="no scenario named 'nope'"):
        load_scenario("nope")


def test_failures_option() -> None:
    s = load_scenario("paper", failures=[(4, 100)])
    assert [(f.count, f.step) for f in s.failures] == [(4, 100)]
    with pytest.raises(ScenarioError, match=r"failures\[0\].count: must be in \[0, 10\]"):
        load_scenario("paper", failures=[(11, 100)])


def test_a_resolved_scenario_reads_back_from_its_json(tmp_path: Path) -> None:
    """`gcs serve --spawn` hands the vehicles its scenario.json: the same scenario, hash and all."""
    flown = load_scenario("paper", steps=33, overrides=["iapf.k_att=8"], failures=[(2, 10)])
    path = tmp_path / "scenario.json"
    path.write_text(json.dumps(scenario_to_dict(flown), indent=1, sort_keys=True) + "\n")
    again = load_scenario(str(path))
    assert again == flown and scenario_hash(again) == scenario_hash(flown)


def test_a_broken_json_scenario_names_the_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "scenario.json"
    path.write_text('{\n  "name": "x",\n  oops\n}\n')
    with pytest.raises(ScenarioError) as err:
        load_scenario(str(path))
    assert str(err.value).startswith(f"{path}:3: not valid JSON")
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(str(tmp_path / "gone.json"))


def test_the_start_cell_table_is_start_cells_worked_out_once() -> None:
    """A process of K vehicles looks its start cells up K times: once per scenario."""
    s = load_scenario("paper", uavs=300)
    table = start_cell_table(s)
    assert table == tuple(start_cells(s)) and len(table) == 300
    assert start_cell_table(s) is table
    assert start_cell_table(load_scenario("paper", uavs=12)) == tuple(
        start_cells(load_scenario("paper", uavs=12))
    )
